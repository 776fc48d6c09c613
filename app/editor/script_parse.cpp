// Parsing editor scripts (script.hpp): words, quotes, each action's
// arguments, with the line and column of every problem. Kept apart from the
// runner so the fuzz target links the parser alone.
#include "app/editor/script.hpp"

#include <algorithm>
#include <optional>

#include "sequence/parser.hpp"

#include <cmath>
#include <filesystem>
#include <sstream>

namespace traverse::editor {

namespace {

struct Token {
    std::string text;
    int column = 0;  // 1-based
    bool quoted = false;
};

struct LineError {
    int column = 0;
    std::string message;
};

// Words separated by spaces; "double quotes" keep spaces, with \n, \t, \" and \\
// inside (and \r, dropped: a CRLF line end copied into .seq text). Any other
// escape is an error, not its letter.
std::vector<Token> tokenize(const std::string& line, LineError* error) {
    std::vector<Token> out;
    size_t i = 0;
    while (i < line.size()) {
        if (line[i] == ' ' || line[i] == '\t' || line[i] == '\r') {
            ++i;
            continue;
        }
        if (line[i] == '#') break;
        Token t;
        t.column = int(i) + 1;
        if (line[i] == '"') {
            t.quoted = true;
            ++i;
            bool closed = false;
            while (i < line.size()) {
                const char c = line[i];
                if (c == '"') {
                    closed = true;
                    ++i;
                    break;
                }
                if (c == '\\' && i + 1 < line.size()) {
                    const char n = line[i + 1];
                    if (n == 'r') {  // a CR inside .seq text is part of a CRLF line end: dropped
                        i += 2;
                        continue;
                    }
                    if (n != 'n' && n != 't' && n != '"' && n != '\\') {
                        *error = {int(i) + 1, std::string("unknown escape \"\\") + n +
                                                  "\" in quoted text: the escapes are \\n, \\t, \\r, \\\" and \\\\ "
                                                  "(write \\\\ for a backslash)"};
                        return {};
                    }
                    t.text += n == 'n' ? '\n' : n == 't' ? '\t' : n;
                    i += 2;
                    continue;
                }
                t.text += c;
                ++i;
            }
            if (!closed) {
                *error = {t.column, "the quote opened here is not closed"};
                return {};
            }
        } else {
            while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') t.text += line[i++];
        }
        out.push_back(std::move(t));
    }
    return out;
}

std::optional<double> to_number(const std::string& s) {
    if (s.empty()) return std::nullopt;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end != s.c_str() + s.size() || !std::isfinite(v)) return std::nullopt;
    return v;
}

std::optional<int> to_int(const std::string& s) {
    const std::optional<double> v = to_number(s);
    if (!v || *v != std::floor(*v) || std::abs(*v) > 1e9) return std::nullopt;
    return int(*v);
}



class LineParser {
public:
    LineParser(std::vector<Token> tokens, std::string base, std::string line)
        : t_(std::move(tokens)), base_(std::move(base)), line_(std::move(line)) {}

    // Parses one line into a step; false with error_ set on bad syntax.
    bool parse(ScriptStep& step);
    LineError error_;

private:
    bool fail(size_t token, const std::string& message) {
        error_ = {token < t_.size() ? t_[token].column : (t_.empty() ? 1 : t_.back().column + int(t_.back().text.size()) + 1),
                  message};
        return false;
    }
    bool need(size_t count, const std::string& usage) {
        if (t_.size() < count) return fail(t_.size(), "missing argument: " + usage);
        return true;
    }
    bool at_most(size_t count, const std::string& usage) {
        if (t_.size() > count) return fail(count, "unexpected '" + t_[count].text + "': " + usage);
        return true;
    }
    bool number(size_t i, double& out, const char* what) {
        if (i >= t_.size()) return fail(i, std::string("missing ") + what);
        const std::optional<double> v = to_number(t_[i].text);
        if (!v) return fail(i, std::string("expected ") + what + " (a number), found '" + t_[i].text + "'");
        out = *v;
        return true;
    }
    bool integer(size_t i, int& out, const char* what) {
        if (i >= t_.size()) return fail(i, std::string("missing ") + what);
        const std::optional<int> v = to_int(t_[i].text);
        if (!v) return fail(i, std::string("expected ") + what + " (a whole number), found '" + t_[i].text + "'");
        out = *v;
        return true;
    }
    std::string path(size_t i) const {
        const std::filesystem::path p = t_[i].text;
        return p.is_absolute() || base_.empty() ? p.string() : (std::filesystem::path(base_) / p).string();
    }
    // A .seq command from tokens [from, end).
    bool command(size_t from, Command& out) {
        if (from >= t_.size()) return fail(from, "missing the command (ARC length=L [radius=R] or TURN heading=H|by=D)");
        std::string text = line_.substr(size_t(t_[from].column - 1));
        if (const size_t hash = text.find('#'); hash != std::string::npos) text.resize(hash);
        Loaded<Sequence> s = parse_sequence(text, "command");
        if (!s.ok() || s.value->commands.size() != 1) {
            const std::string msg = s.errors.empty() ? "expected one command" : s.errors.front().message;
            const int col = s.errors.empty() ? 0 : s.errors.front().column;
            error_ = {t_[from].column + std::max(0, col - 1), msg};
            return false;
        }
        out = s.value->commands.front();
        return true;
    }
    bool key_values(size_t from, std::vector<std::pair<std::string, std::string>>& out) {
        for (size_t i = from; i < t_.size(); ++i) {
            const size_t eq = t_[i].text.find('=');
            if (eq == std::string::npos || eq == 0 || eq + 1 == t_[i].text.size())
                return fail(i, "expected key=value, found '" + t_[i].text + "'");
            out.emplace_back(t_[i].text.substr(0, eq), t_[i].text.substr(eq + 1));
        }
        return true;
    }

    std::vector<Token> t_;
    std::string base_;
    std::string line_;  // as written: a command's text is parsed as typed, so its columns are the line's
};

bool LineParser::parse(ScriptStep& step) {
    using K = Action::Kind;
    const std::string verb = t_[0].text;
    Action& a = step.action;
    step.type = ScriptStep::Type::Do;
    if (verb == "open") {
        if (!need(2, "open SCENARIO.json") || !at_most(2, "open SCENARIO.json")) return false;
        a.kind = K::Open;
        a.path = path(1);
    } else if (verb == "load") {
        if (!need(3, "load telemetry|model|keepout|materials|sequence FILE") || !at_most(3, "load KIND FILE")) return false;
        static const char* kKinds[] = {"telemetry", "model", "keepout", "materials", "sequence", "terrain", "rover"};
        if (std::find(std::begin(kKinds), std::end(kKinds), t_[1].text) == std::end(kKinds))
            return fail(1, "expected telemetry, model, keepout, materials, sequence, terrain or rover, found '" + t_[1].text +
                               "'");
        a.kind = K::Load;
        a.what = t_[1].text;
        a.path = path(2);
    } else if (verb == "append") {
        a.kind = K::Append;
        if (!command(1, a.command)) return false;
    } else if (verb == "insert") {
        a.kind = K::Insert;
        if (!integer(1, a.index, "the command number N") || !command(2, a.command)) return false;
    } else if (verb == "edit") {
        a.kind = K::Edit;
        if (!integer(1, a.index, "the command number N")) return false;
        if (!need(3, "edit N key=value...") || !key_values(2, a.params)) return false;
        // The values are checked when the line runs (append's rules, in the
        // session): a bad value is a failed action that `expect error` catches.
    } else if (verb == "delete") {
        a.kind = K::Delete;
        if (!integer(1, a.index, "the command number N") || !at_most(2, "delete N")) return false;
    } else if (verb == "move") {
        a.kind = K::Move;
        if (!integer(1, a.index, "the command number N") || !integer(2, a.index2, "the new position M") ||
            !at_most(3, "move N M"))
            return false;
    } else if (verb == "text") {
        if (!need(2, "text \"<.seq text>\"") || !at_most(2, "text \"<.seq text with \\n>\" (quote it)")) return false;
        a.kind = K::Text;
        a.text = t_[1].text;
    } else if (verb == "goto") {
        a.kind = K::Goto;
        if (!number(1, a.point.x(), "X") || !number(2, a.point.y(), "Y") || !at_most(3, "goto X Y")) return false;
    } else if (verb == "keepout") {
        if (!need(3, "keepout add NAME X1 Y1 X2 Y2 X3 Y3 ... | keepout move NAME K X Y | keepout delete NAME"))
            return false;
        a.name = t_[2].text;
        if (t_[1].text == "add") {
            a.kind = K::KeepoutAdd;
            if ((t_.size() - 3) % 2 != 0)
                return fail(t_.size() - 1, "vertices come in X Y pairs (a zone name with spaces goes in double quotes)");
            if (t_.size() < 9) return fail(t_.size(), "a zone needs at least 3 vertices (X1 Y1 X2 Y2 X3 Y3)");
            for (size_t i = 3; i + 1 < t_.size(); i += 2) {
                Vec2 p;
                if (!number(i, p.x(), "X") || !number(i + 1, p.y(), "Y")) return false;
                a.points.push_back(p);
            }
        } else if (t_[1].text == "move") {
            a.kind = K::KeepoutMove;
            if (!integer(3, a.index, "the vertex number K (a zone name with spaces goes in double quotes)") || !number(4, a.point.x(), "X") ||
                !number(5, a.point.y(), "Y") || !at_most(6, "keepout move NAME K X Y"))
                return false;
        } else if (t_[1].text == "delete") {
            a.kind = K::KeepoutDelete;
            if (!at_most(3, "keepout delete NAME")) return false;
        } else {
            return fail(1, "expected add, move or delete, found '" + t_[1].text + "'");
        }
    } else if (verb == "effect") {
        if (!need(3, "effect on NAME [key=value...] | effect off NAME")) return false;
        a.name = t_[2].text;
        if (t_[1].text == "on") {
            a.kind = K::EffectOn;
            if (!key_values(3, a.params)) return false;
        } else if (t_[1].text == "off") {
            a.kind = K::EffectOff;
            if (!at_most(3, "effect off NAME")) return false;
        } else {
            return fail(1, "expected on or off, found '" + t_[1].text + "'");
        }
    } else if (verb == "param") {
        a.kind = K::Param;
        if (!need(3, "param LABEL.PARAM VALUE") || !number(2, a.value, "VALUE") || !at_most(3, "param LABEL.PARAM VALUE"))
            return false;
        a.name = t_[1].text;
    } else if (verb == "slip") {
        if (!need(2, "slip on|off") || !at_most(2, "slip on|off")) return false;
        if (t_[1].text != "on" && t_[1].text != "off") return fail(1, "expected on or off, found '" + t_[1].text + "'");
        a.kind = K::Slip;
        a.flag = t_[1].text == "on";
    } else if (verb == "undo" || verb == "redo") {
        if (!at_most(1, verb)) return false;
        a.kind = verb == "undo" ? K::Undo : K::Redo;
    } else if (verb == "view") {
        if (!need(2, "view top|oblique|chase|NAME, or view save NAME")) return false;
        if (t_[1].text == "save") {
            if (!need(3, "view save NAME") || !at_most(3, "view save NAME")) return false;
            a.kind = K::SaveView;
            a.name = t_[2].text;
        } else {
            if (!at_most(2, "view top|oblique|chase|NAME")) return false;
            a.kind = K::View;
            a.what = t_[1].text;
        }
    } else if (verb == "camera") {
        a.kind = K::Camera;
        if (!number(1, a.eye_m.x(), "EX") || !number(2, a.eye_m.y(), "EY") || !number(3, a.eye_m.z(), "EZ") ||
            !number(4, a.target_m.x(), "TX") || !number(5, a.target_m.y(), "TY") || !number(6, a.target_m.z(), "TZ"))
            return false;
        if (t_.size() > 7 && !number(7, a.value, "FOV")) return false;
        if (!at_most(8, "camera EX EY EZ TX TY TZ [FOV]")) return false;
    } else if (verb == "orbit" || verb == "pan") {
        a.kind = verb == "orbit" ? K::Orbit : K::Pan;
        const char* u = verb == "orbit" ? "orbit DYAW_DEG DELEVATION_DEG" : "pan RIGHT UP (in view heights)";
        if (!number(1, a.value, verb == "orbit" ? "DYAW_DEG" : "RIGHT") ||
            !number(2, a.value2, verb == "orbit" ? "DELEVATION_DEG" : "UP") || !at_most(3, u))
            return false;
    } else if (verb == "zoom") {
        a.kind = K::Zoom;
        if (!number(1, a.value, "F (below 1: closer)") || !at_most(2, "zoom F")) return false;
        if (a.value <= 0) return fail(1, "the zoom factor must be positive");
    } else if (verb == "print") {
        if (!at_most(1, "print")) return false;
        step.type = ScriptStep::Type::Print;
    } else if (verb == "scrub") {
        a.kind = K::Scrub;
        if (!number(1, a.value, "T (0..1)") || !at_most(2, "scrub T")) return false;
        if (a.value < 0 || a.value > 1) return fail(1, "T is a fraction of the drive, 0..1");
    } else if (verb == "select") {
        a.kind = K::Select;
        if (!integer(1, a.index, "the command number N (0: none)") || !at_most(2, "select N")) return false;
    } else if (verb == "colour" || verb == "color") {
        if (!need(2, "colour shaded|slope|material") || !at_most(2, "colour shaded|slope|material")) return false;
        if (t_[1].text != "shaded" && t_[1].text != "slope" && t_[1].text != "material")
            return fail(1, "expected shaded, slope or material, found '" + t_[1].text + "'");
        a.kind = K::Colour;
        a.what = t_[1].text;
    } else if (verb == "save") {
        if (!need(3, "save sequence|scenario|model|session FILE") || !at_most(3, "save KIND FILE")) return false;
        if (t_[1].text != "sequence" && t_[1].text != "scenario" && t_[1].text != "model" && t_[1].text != "session")
            return fail(1, "expected sequence, scenario, model or session, found '" + t_[1].text + "'");
        a.kind = K::Save;
        a.what = t_[1].text;
        a.path = path(2);
    } else if (verb == "diagnose") {
        if (!at_most(1, "diagnose")) return false;
        a.kind = K::Diagnose;
    } else if (verb == "fit") {
        if (!at_most(2, "fit [EFFECT]")) return false;
        a.kind = K::Fit;
        if (t_.size() > 1) a.name = t_[1].text;
    } else if (verb == "wait") {
        if (!at_most(1, "wait")) return false;
        step.type = ScriptStep::Type::Wait;
    } else if (verb == "screenshot") {
        if (!need(2, "screenshot FILE.png [WxH] [viewport|window]")) return false;
        {
            std::string lower = t_[1].text;
            for (char& c : lower) c = char(std::tolower(static_cast<unsigned char>(c)));
            if (lower.size() < 5 || lower.compare(lower.size() - 4, 4, ".png") != 0)
                return fail(1, "a screenshot is a PNG: name it FILE.png");
        }
        step.type = ScriptStep::Type::Screenshot;
        step.shot.path = path(1);
        for (size_t i = 2; i < t_.size(); ++i) {
            const std::string& w = t_[i].text;
            if (w == "viewport" || w == "window") {
                step.shot.viewport_only = w == "viewport";
                continue;
            }
            const size_t x = w.find('x');
            const std::optional<int> W = x == std::string::npos ? std::nullopt : to_int(w.substr(0, x));
            const std::optional<int> H = x == std::string::npos ? std::nullopt : to_int(w.substr(x + 1));
            if (!W || !H) return fail(i, "expected WxH (e.g. 1280x720), viewport or window, found '" + w + "'");
            if (*W < 16 || *H < 16 || *W > 8192 || *H > 8192) return fail(i, "a picture is 16 to 8192 pixels a side");
            step.shot.width_px = *W;
            step.shot.height_px = *H;
        }
    } else if (verb == "expect") {
        step.type = ScriptStep::Type::Expect;
        if (!need(2, "expect commands|end|yaw|violation|clean|error ...")) return false;
        Expectation& e = step.expect;
        const std::string& what = t_[1].text;
        if (what == "commands") {
            e.kind = Expectation::Kind::Commands;
            int n = 0;
            if (!integer(2, n, "N") || !at_most(3, "expect commands N")) return false;
            if (n < 0) return fail(2, "a command count cannot be negative, found " + t_[2].text);
            e.a = n;
        } else if (what == "end") {
            e.kind = Expectation::Kind::End;
            e.tol = 0.05;
            if (!number(2, e.a, "X") || !number(3, e.b, "Y")) return false;
            if (t_.size() > 4 && !number(4, e.tol, "TOL")) return false;
            if (!at_most(5, "expect end X Y [TOL]")) return false;
            if (e.tol < 0) return fail(4, "a tolerance cannot be negative, found " + t_[4].text + " (metres)");
        } else if (what == "yaw") {
            e.kind = Expectation::Kind::Yaw;
            e.tol = 1.0;
            if (!number(2, e.a, "DEG")) return false;
            if (t_.size() > 3 && !number(3, e.tol, "TOL")) return false;
            if (!at_most(4, "expect yaw DEG [TOL]")) return false;
            if (e.tol < 0) return fail(3, "a tolerance cannot be negative, found " + t_[3].text + " (degrees)");
        } else if (what == "violation") {
            e.kind = Expectation::Kind::Violation;
            if (!need(3, "expect violation CODE") || !at_most(3, "expect violation CODE")) return false;
            e.code = t_[2].text;
        } else if (what == "rms") {
            e.kind = Expectation::Kind::Rms;
            if (!number(2, e.a, "M (metres)") || !at_most(3, "expect rms M")) return false;
            if (e.a < 0) return fail(2, "an RMS error cannot be negative, found " + t_[2].text);
        } else if (what == "candidate") {
            e.kind = Expectation::Kind::Candidate;
            if (!need(3, "expect candidate EFFECT") || !at_most(3, "expect candidate EFFECT")) return false;
            e.code = t_[2].text;
        } else if (what == "clean" || what == "error") {
            e.kind = what == "clean" ? Expectation::Kind::Clean : Expectation::Kind::Error;
            if (!at_most(2, "expect " + what)) return false;
        } else {
            return fail(1, "expected commands, end, yaw, violation, clean, error, rms or candidate, found '" + what + "'");
        }
    } else {
        return fail(0, "unknown action '" + verb +
                           "' (open, load, append, insert, edit, delete, move, text, goto, keepout, effect, param, "
                           "slip, undo, redo, view, camera, orbit, pan, zoom, scrub, select, colour, diagnose, fit, wait, print, screenshot, "
                           "save, expect)");
    }
    return true;
}

}  // namespace

Loaded<std::vector<ScriptStep>> parse_script(const std::string& text, const std::string& file,
                                             const std::string& base_dir) {
    Loaded<std::vector<ScriptStep>> out;
    std::vector<ScriptStep> steps;
    std::istringstream in(text);
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
        ++number;
        if (number == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte-order mark
        LineError err;
        std::vector<Token> tokens = tokenize(line, &err);
        if (!err.message.empty()) {
            out.errors.push_back({file, number, err.column, "", err.message});
            continue;
        }
        if (tokens.empty()) continue;
        ScriptStep step;
        step.line = number;
        const size_t b = line.find_first_not_of(" \t"), e = line.find_last_not_of(" \t\r");
        step.source = line.substr(b, e - b + 1);
        LineParser p(std::move(tokens), base_dir, line);
        if (!p.parse(step)) {
            out.errors.push_back({file, number, p.error_.column, "", p.error_.message});
            continue;
        }
        steps.push_back(std::move(step));
    }
    if (out.errors.empty()) out.value = std::move(steps);
    return out;
}

}  // namespace traverse::editor
