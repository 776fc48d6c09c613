#include "sequence/record.hpp"

#include "sequence/parser.hpp"

#include <cmath>

namespace traverse {
namespace {

const char* const kTopKeys[] = {"format", "version", "tool", "created_utc", "forced", "passed", "frame",
                                "scenario", "model", "rules", "no_slip", "step_m", "step_deg", "inputs",
                                "commands", "seq_text", "predictions", "checks", "rules_used", "model_used"};

Json exact_json(const RoverState& s) {
    return {{"x_m", s.pose.x_m},         {"y_m", s.pose.y_m},         {"z_m", s.z_m},
            {"roll_rad", s.roll_rad},    {"pitch_rad", s.pitch_rad},  {"yaw_rad", s.pose.yaw_rad},
            {"rocker_rad", s.rocker_rad}, {"bogie_left_rad", s.bogie_left_rad},
            {"bogie_right_rad", s.bogie_right_rad}};
}

bool is_hex64(const std::string& s) {
    if (s.size() != 64) return false;
    for (char c : s)
        if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
    return true;
}

}  // namespace

std::string record_seq_text(const SequenceRecord& r) {
    std::string out;
    for (const std::string& c : r.commands) out += c + "\n";
    return out;
}

bool is_record(const Json& j) {
    return j.is_object() && j.contains("format") && j["format"].is_string() && j["format"] == kRecordFormat;
}

Json record_to_json(const SequenceRecord& r) {
    Json j = r.extra.is_object() ? r.extra : Json::object();
    j["format"] = kRecordFormat;
    j["version"] = r.version;
    j["tool"] = {{"name", "traverse"}, {"version", r.tool_version}};
    j["created_utc"] = r.created_utc;
    j["forced"] = r.forced;
    j["passed"] = r.passed;
    j["frame"] = r.frame;
    j["scenario"] = r.scenario;
    j["model"] = r.model.empty() ? Json(nullptr) : Json(r.model);
    j["rules"] = r.rules.empty() ? Json(nullptr) : Json(r.rules);
    j["no_slip"] = r.no_slip;
    j["step_m"] = r.step_m;
    j["step_deg"] = r.step_deg;
    Json inputs = Json::array();
    for (const RecordInput& in : r.inputs)
        inputs.push_back({{"role", in.role}, {"path", in.path}, {"sha256", in.sha256}, {"bytes", in.bytes}});
    j["inputs"] = inputs;
    Json commands = Json::array();
    for (size_t i = 0; i < r.commands.size(); ++i)
        commands.push_back({{"index", i}, {"text", r.commands[i]},
                            {"source", i < r.source.size() ? Json(r.source[i]) : Json(nullptr)}});
    j["commands"] = commands;
    j["seq_text"] = record_seq_text(r);
    auto pred = [](const RecordPrediction& p) -> Json {
        if (!p.present) return nullptr;
        return {{"completed", p.completed}, {"distance_m", p.distance_m}, {"end_exact", exact_json(p.end)}};
    };
    j["predictions"] = {{"no_slip", pred(r.no_slip_prediction)}, {"slip", pred(r.slip_prediction)}};
    j["checks"] = r.checks;
    j["rules_used"] = r.rules_used;
    j["model_used"] = r.model_used;
    return j;
}

Loaded<SequenceRecord> parse_record(std::string_view text, const std::string& file) {
    Loaded<SequenceRecord> out;
    Loaded<Json> doc = parse_json_text(std::string(text), file);
    if (!doc.ok()) {
        out.errors = doc.errors;
        return out;
    }
    const Json& j = *doc.value;
    JsonReader r(file, out.errors);
    if (!is_record(j)) {
        r.error("/format", std::string("not a sequence record: expected \"format\": \"") + kRecordFormat +
                               "\" (traverse export writes records)");
        return out;
    }
    SequenceRecord rec;
    if (auto v = r.number(j, "", "version", true)) {
        if (*v != 1) r.error("/version", "this traverse reads record version 1, found " + Json(*v).dump());
    }
    if (const Json* t = r.member(j, "", "tool", true)) {
        if (auto v = r.string(*t, "/tool", "version", true)) rec.tool_version = *v;
    }
    if (auto v = r.string(j, "", "created_utc", true)) rec.created_utc = *v;
    auto flag = [&](const char* key, bool& dst) {
        const Json* v = r.member(j, "", key, true);
        if (!v) return;
        if (!v->is_boolean()) r.error(std::string("/") + key, "expected true or false");
        else dst = v->get<bool>();
    };
    flag("forced", rec.forced);
    flag("passed", rec.passed);
    flag("no_slip", rec.no_slip);
    if (auto v = r.string(j, "", "frame", true)) {
        if (*v != "site" && *v != "mer") r.error("/frame", "expected \"site\" or \"mer\", found \"" + *v + "\"");
        rec.frame = *v;
    }
    if (auto v = r.string(j, "", "scenario", true)) {
        if (v->empty()) r.error("/scenario", "must not be empty");
        rec.scenario = *v;
    }
    auto optional_path = [&](const char* key, std::string& dst) {
        const Json* v = r.member(j, "", key, false);
        if (!v || v->is_null()) return;
        if (!v->is_string() || v->get<std::string>().empty()) r.error(std::string("/") + key, "expected a path or null");
        else dst = v->get<std::string>();
    };
    optional_path("model", rec.model);
    optional_path("rules", rec.rules);
    if (auto v = r.number(j, "", "step_m", true)) {
        if (*v < 1e-4 || *v > 1.0) r.error("/step_m", "expected a drive step from 0.0001 to 1 m");
        rec.step_m = *v;
    }
    if (auto v = r.number(j, "", "step_deg", true)) {
        if (*v < 0.01 || *v > 10.0) r.error("/step_deg", "expected a turn step from 0.01 to 10 degrees");
        rec.step_deg = *v;
    }
    if (const Json* in = r.member(j, "", "inputs", true)) {
        if (!in->is_array() || in->empty()) r.error("/inputs", "expected the list of input files with their sha256");
        else
            for (size_t i = 0; i < in->size(); ++i) {
                const std::string p = "/inputs/" + std::to_string(i);
                RecordInput ri;
                auto role = r.string((*in)[i], p, "role", true);
                auto path = r.string((*in)[i], p, "path", true);
                auto sha = r.string((*in)[i], p, "sha256", true);
                if (!role || !path || !sha) continue;
                if (path->empty()) r.error(p + "/path", "must not be empty");
                if (!is_hex64(*sha)) r.error(p + "/sha256", "expected 64 lowercase hexadecimal digits");
                ri.role = *role;
                ri.path = *path;
                ri.sha256 = *sha;
                if (auto b = r.number((*in)[i], p, "bytes", false); b && *b >= 0 && *b < 9e15) ri.bytes = uint64_t(*b);
                rec.inputs.push_back(ri);
            }
    }
    if (const Json* c = r.member(j, "", "commands", true)) {
        if (!c->is_array() || c->empty()) {
            r.error("/commands", "expected the list of commands");
        } else if (c->size() > 100'000) {
            r.error("/commands", "more than 100,000 commands");
        } else {
            for (size_t i = 0; i < c->size(); ++i) {
                const std::string p = "/commands/" + std::to_string(i);
                auto t = r.string((*c)[i], p, "text", true);
                if (!t) continue;
                // Canonical text is one command, exactly as canonical_text writes it.
                Loaded<Sequence> one = parse_sequence(*t, file + ":" + p.substr(1));
                if (!one.ok() || one.value->commands.size() != 1) {
                    r.error(p + "/text", "not one ARC or TURN command: '" + *t + "'");
                    continue;
                }
                if (canonical_text(one.value->commands[0]) != *t)
                    r.error(p + "/text", "not in canonical form: '" + *t + "' (expected '" +
                                             canonical_text(one.value->commands[0]) + "')");
                rec.commands.push_back(*t);
                const Json& src = (*c)[i].is_object() && (*c)[i].contains("source") ? (*c)[i]["source"] : Json();
                rec.source.push_back(src.is_string() ? src.get<std::string>() : std::string());
            }
        }
    }
    if (auto s = r.string(j, "", "seq_text", true); s && out.errors.empty() && *s != record_seq_text(rec))
        r.error("/seq_text", "does not match the commands (the record was edited?)");
    if (const Json* p = r.member(j, "", "predictions", true)) {
        auto pred = [&](const char* key, RecordPrediction& dst, bool required) {
            const Json* v = p->is_object() ? r.member(*p, "/predictions", key, true) : nullptr;
            if (!v) return;
            if (v->is_null()) {
                if (required) r.error(std::string("/predictions/") + key, "missing prediction");
                return;
            }
            const std::string path = std::string("/predictions/") + key;
            dst.present = true;
            if (const Json* c = r.member(*v, path, "completed", true)) {
                if (!c->is_boolean()) r.error(path + "/completed", "expected true or false");
                else dst.completed = c->get<bool>();
            }
            if (auto d = r.number(*v, path, "distance_m", true)) dst.distance_m = *d;
            const Json* e = r.member(*v, path, "end_exact", true);
            if (!e) return;
            const std::string ep = path + "/end_exact";
            double* slots[] = {&dst.end.pose.x_m, &dst.end.pose.y_m, &dst.end.z_m, &dst.end.roll_rad,
                               &dst.end.pitch_rad, &dst.end.pose.yaw_rad, &dst.end.rocker_rad,
                               &dst.end.bogie_left_rad, &dst.end.bogie_right_rad};
            const char* keys[] = {"x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "rocker_rad",
                                  "bogie_left_rad", "bogie_right_rad"};
            for (int k = 0; k < 9; ++k)
                if (auto d = r.number(*e, ep, keys[k], true)) *slots[k] = *d;
        };
        if (!p->is_object()) r.error("/predictions", "expected {\"no_slip\": ..., \"slip\": ...}");
        else {
            pred("no_slip", rec.no_slip_prediction, true);
            pred("slip", rec.slip_prediction, false);
        }
    }
    if (const Json* c = r.member(j, "", "checks", true)) {
        if (!c->is_array()) r.error("/checks", "expected the list of checks");
        else rec.checks = *c;
    }
    if (const Json* c = r.member(j, "", "rules_used", false)) rec.rules_used = *c;
    if (const Json* c = r.member(j, "", "model_used", false)) rec.model_used = *c;
    for (auto it = j.begin(); it != j.end(); ++it) {
        bool known = false;
        for (const char* k : kTopKeys) known = known || it.key() == k;
        if (!known) rec.extra[it.key()] = it.value();
    }
    if (out.errors.empty()) out.value = std::move(rec);
    return out;
}

}  // namespace traverse
