#include "app/editor/script.hpp"

#include "assets/json_util.hpp"  // edit_distance
#include "sim/rehearsal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace traverse::editor {

namespace {

double wrap_deg(double d) {
    d = std::fmod(d + 180.0, 360.0);
    if (d < 0) d += 360.0;
    return d - 180.0;
}

std::string fmt(double v, int decimals = 3) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return buf;
}

const char* kind_name(Event::Kind k) {
    switch (k) {
    case Event::Kind::Stop: return "stop";
    case Event::Kind::Violation: return "violation";
    case Event::Kind::Warning: return "warning";
    default: return "info";
    }
}

}  // namespace

std::string session_summary(const Session& s) {
    if (!s.has_world()) return "no scenario open";
    std::string out = std::to_string(s.commands().size()) + (s.commands().size() == 1 ? " command" : " commands");
    const Rehearsal* r = s.current();
    if (!r || r->samples.empty()) return out + ", no rehearsal";
    const Sample& e = r->samples.back();
    char buf[240];
    std::snprintf(buf, sizeof buf, ", end x %.3f y %.3f z %.3f m yaw %.2f deg, %.2f m driven, %s%s", e.state.pose.x_m,
                  e.state.pose.y_m, e.state.z_m, wrap_deg(rad_to_deg(e.state.pose.yaw_rad)), e.distance_m,
                  r->completed ? "completed" : "STOPPED", s.slip_shown() ? " (with the model)" : "");
    out += buf;
    std::string bad;
    for (const Event& ev : r->events)
        if (ev.kind == Event::Kind::Violation || ev.kind == Event::Kind::Stop)
            bad += (bad.empty() ? "" : ", ") + ev.code + " (command " +
                   (ev.command < 0 ? std::string("start") : std::to_string(ev.command + 1)) + ")";
    out += bad.empty() ? ", clean" : ", " + bad;
    if (s.result() && s.result()->comparison) {
        std::snprintf(buf, sizeof buf, ", RMS position error %.3f m", s.result()->comparison->overall.position_m.rms);
        out += buf;
    }
    return out;
}

std::string check_expectation(const Session& s, const Expectation& e) {
    using K = Expectation::Kind;
    if (e.kind == K::Commands) {
        const size_t n = s.commands().size();
        if (double(n) == e.a) return "";
        return "expected " + std::to_string(int(e.a)) + " commands, found " + std::to_string(n);
    }
    if (e.kind == K::Candidate) {
        const auto& d = s.investigation().diagnosis;
        if (!d) return "expected a diagnosis ranking '" + e.code + "' first, found no diagnosis (run diagnose)";
        const std::string top = d->candidates.empty() ? std::string("no candidate") : d->candidates.front().effect;
        const bool sig = !d->candidates.empty() && d->candidates.front().significant;
        if (sig && (top == e.code || d->candidates.front().add == e.code)) return "";
        return "expected '" + e.code + "' ranked first and significant, found " + top + (sig ? "" : " (not significant)");
    }
    if (e.kind == K::Rms) {
        const auto res = s.result();
        if (!res || !res->comparison) return "expected an RMS position error, found no telemetry compared";
        const double rms = res->comparison->overall.position_m.rms;
        if (rms <= e.a) return "";
        return "expected the RMS position error at most " + fmt(e.a) + " m, found " + fmt(rms) + " m";
    }
    const Rehearsal* r = s.current();
    if (!s.has_world()) return "expected a rehearsal, found no scenario open";
    if (!r || r->samples.empty()) return "expected a rehearsal, found none";
    const Sample& end = r->samples.back();
    switch (e.kind) {
    case K::End: {
        const double d = std::hypot(end.state.pose.x_m - e.a, end.state.pose.y_m - e.b);
        if (d <= e.tol) return "";
        return "expected the end within " + fmt(e.tol) + " m of (" + fmt(e.a) + ", " + fmt(e.b) + "), found (" +
               fmt(end.state.pose.x_m) + ", " + fmt(end.state.pose.y_m) + "), " + fmt(d) + " m away" +
               (r->completed ? "" : " (the drive stopped)");
    }
    case K::Yaw: {
        const double yaw = rad_to_deg(end.state.pose.yaw_rad);
        const double d = std::abs(wrap_deg(yaw - e.a));
        if (d <= e.tol) return "";
        return "expected the end heading within " + fmt(e.tol, 2) + " deg of " + fmt(e.a, 2) + ", found " +
               fmt(wrap_deg(yaw), 2) + " deg";
    }
    case K::Violation:
    case K::Clean: {
        std::string found;
        bool hit = false;
        for (const Event& ev : r->events) {
            if (ev.kind != Event::Kind::Violation && ev.kind != Event::Kind::Stop) continue;
            if (ev.code == e.code) hit = true;
            found += (found.empty() ? "" : ", ") + ev.code + " (" + kind_name(ev.kind) + ", command " +
                     (ev.command < 0 ? std::string("start") : std::to_string(ev.command + 1)) + ")";
        }
        if (e.kind == K::Clean)
            return found.empty() ? "" : "expected a clean drive, found " + found;
        // The flight rules the events do not judge (keep-in, goal: the validation panel's too).
        for (const RuleViolation& v : s.result()->rule_violations) {
            if (v.code == e.code) hit = true;
            found += (found.empty() ? "" : ", ") + v.code + " (rule, " +
                     (v.command < 0 ? std::string("start") : "command " + std::to_string(v.command + 1)) + ")";
        }
        // traverse check's rule codes name the events they judge.
        static const std::vector<std::pair<std::string, std::vector<std::string>>> kCheckCodes = {
            {rule::kTerrain, {"hole", "off_terrain"}},
            {rule::kStability, {"unstable"}},
            {rule::kClearance, {"high_centre"}},
            {rule::kStopped, {}},  // any stop
        };
        for (const auto& [code, events] : kCheckCodes) {
            if (code != e.code) continue;
            for (const Event& ev : r->events) {
                if (ev.kind != Event::Kind::Violation && ev.kind != Event::Kind::Stop) continue;
                hit |= events.empty() ? ev.kind == Event::Kind::Stop
                                      : std::find(events.begin(), events.end(), ev.code) != events.end();
            }
        }
        if (hit) return "";
        // A code no event or rule here has (a typing slip) is named as such.
        std::vector<std::string> known = violation_codes();
        known.insert(known.end(), std::begin(kEditorRuleCodes), std::end(kEditorRuleCodes));
        for (const auto& entry : kCheckCodes) known.push_back(entry.first);
        std::string unknown;
        if (std::find(known.begin(), known.end(), e.code) == known.end()) {
            unknown = " ('" + e.code + "' is no event's or rule's code";
            for (const std::string& c : known)
                if (edit_distance(c, e.code) <= 2) {
                    unknown += ": did you mean '" + c + "'?";
                    break;
                }
            unknown += ")";
        }
        return "expected a violation '" + e.code + "'" + unknown + ", found " +
               (found.empty() ? std::string("none") : found);
    }
    default:
        return "";
    }
}

int run_script(Session& session, const std::vector<ScriptStep>& steps, const std::string& file, ScriptHost* host,
               std::FILE* err) {
    for (size_t i = 0; i < steps.size(); ++i) {
        const ScriptStep& st = steps[i];
        const std::string where = file + ":" + std::to_string(st.line) + ": ";
        const bool next_expects_error = i + 1 < steps.size() && steps[i + 1].type == ScriptStep::Type::Expect &&
                                        steps[i + 1].expect.kind == Expectation::Kind::Error;
        std::string failure;  // a failed action's message
        const size_t logged = session.log().size();
        switch (st.type) {
        case ScriptStep::Type::Do: {
            // A save saves what the steps before it made: a fit still running finishes first.
            if (st.action.kind == Action::Kind::Save) session.wait();
            const ActionResult r = session.apply(st.action);
            if (!r.ok) failure = r.message;
            break;
        }
        case ScriptStep::Type::Wait:
            session.wait();
            break;
        case ScriptStep::Type::Print:
            session.wait();
            std::printf("%s%s\n", where.c_str(), session_summary(session).c_str());
            std::fflush(stdout);
            break;
        case ScriptStep::Type::Screenshot:
            session.wait();
            failure = host ? host->screenshot(st.shot) : "screenshot: this editor has no renderer";
            break;
        case ScriptStep::Type::Expect: {
            if (st.expect.kind == Expectation::Kind::Error) {
                std::fprintf(err, "%sexpected an error from the previous action, found none\n", where.c_str());
                return 1;
            }
            session.wait();
            const std::string m = check_expectation(session, st.expect);
            if (!m.empty()) {
                std::fprintf(err, "%s%s\n", where.c_str(), m.c_str());
                return 1;
            }
            break;
        }
        }
        if (host) host->after_step();
        // What the step warned of (a file replaced, a command that drives
        // nowhere, inputs changed since a record): the window shows it in its
        // log, a script on stderr.
        for (size_t k = logged; k < session.log().size(); ++k)
            if (session.log()[k].level == LogLine::Level::Warning)
                std::fprintf(err, "%swarning: %s\n", where.c_str(), session.log()[k].text.c_str());
        if (!failure.empty()) {
            std::fprintf(err, "%s%s\n", where.c_str(), failure.c_str());
            if (!next_expects_error) return 1;
            ++i;  // the `expect error` is satisfied; the session goes on
        } else if (next_expects_error && st.type != ScriptStep::Type::Expect) {
            std::fprintf(err, "%s:%d: expected an error from '%s', found none\n", file.c_str(), steps[i + 1].line,
                         st.source.c_str());
            return 1;
        }
    }
    session.wait();
    return 0;
}

}  // namespace traverse::editor
