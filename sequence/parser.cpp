#include "sequence/parser.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <deque>
#include <optional>

namespace traverse {
namespace {

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out) c = char(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

struct Token {
    std::string_view text;
    int column = 0;  // 1-based
};

class LineParser {
public:
    LineParser(std::string_view line, int line_no, const std::string& file, const SequenceLimits& limits,
               std::vector<Diagnostic>& errors, std::vector<Diagnostic>& warnings)
        : line_(line), line_no_(line_no), file_(file), limits_(limits), errors_(errors), warnings_(warnings) {}

    std::optional<Command> parse() {
        std::vector<Token> tokens = tokenize();
        if (tokens.empty()) return std::nullopt;
        const std::string keyword = lower(tokens[0].text);
        struct Arg {
            std::string key;
            double value = 0;
            int column = 0;
        };
        std::vector<Arg> args;
        std::vector<std::string> present;  // keys written, even with a bad value
        bool ok = true;
        for (size_t i = 1; i < tokens.size(); ++i) {
            const Token& t = tokens[i];
            const size_t eq = t.text.find('=');
            if (eq == std::string_view::npos || eq == 0) {
                error(t.column, "expected key=value, found '" + std::string(t.text) + "'");
                ok = false;
                continue;
            }
            const std::string key = lower(t.text.substr(0, eq));
            present.push_back(key);
            const std::string_view val = t.text.substr(eq + 1);
            const int vcol = t.column + int(eq) + 1;
            double v = 0;
            if (val.empty()) {
                error(vcol, "missing value for '" + key + "'");
                ok = false;
                continue;
            }
            const char* b = val.data();
            const char* e = val.data() + val.size();
            if (*b == '+') ++b;
            auto [ptr, ec] = std::from_chars(b, e, v);
            if (ec == std::errc::result_out_of_range) {
                error(vcol, "value '" + std::string(val) + "' for '" + key + "' is out of range");
                ok = false;
                continue;
            }
            if (ec != std::errc() || ptr != e) {
                error(vcol, "expected a number for '" + key + "', found '" + std::string(val) + "'");
                ok = false;
                continue;
            }
            if (!std::isfinite(v)) {
                error(vcol, "value for '" + key + "' must be finite, found '" + std::string(val) + "'");
                ok = false;
                continue;
            }
            for (const Arg& a : args)
                if (a.key == key) {
                    error(t.column, "'" + key + "' given twice");
                    ok = false;
                }
            args.push_back({key, v, t.column});
        }
        auto find = [&](const char* k) -> const Arg* {
            for (const Arg& a : args)
                if (a.key == k) return &a;
            return nullptr;
        };
        auto reject_unknown = [&](std::initializer_list<const char*> known, const char* cmd) {
            for (const Arg& a : args) {
                if (std::none_of(known.begin(), known.end(), [&](const char* k) { return a.key == k; })) {
                    std::string list;
                    for (const char* k : known) list += (list.empty() ? "" : ", ") + std::string(k);
                    error(a.column, "unknown parameter '" + a.key + "' for " + cmd + " (expected " + list + ")");
                    ok = false;
                }
            }
        };
        Command c;
        if (keyword == "arc") {
            reject_unknown({"length", "radius"}, "ARC");
            const Arg* length = find("length");
            const Arg* radius = find("radius");
            if (!length) {
                if (ok && std::find(present.begin(), present.end(), "length") == present.end())
                    error(tokens[0].column, "ARC needs length=<metres>");
                return std::nullopt;
            }
            c.kind = Command::Kind::Arc;
            c.length_m = length->value;
            // Legal (it takes no time and moves nothing) but never what a driver meant.
            if (c.length_m == 0.0)
                warnings_.push_back({file_, line_no_, length->column, "",
                                     "ARC length=0 drives nowhere; remove the command or give its length"});
            if (std::abs(c.length_m) > limits_.max_arc_m) {
                error(length->column, "ARC length " + num(c.length_m) + " m is beyond the " +
                                          num(limits_.max_arc_m) + " m limit of one command; split the drive");
                ok = false;
            }
            if (radius) {
                if (radius->value == 0.0) {
                    error(radius->column, "radius must not be zero (use TURN to turn in place, omit radius to drive straight)");
                    ok = false;
                } else if (std::abs(radius->value) < limits_.min_radius_m) {
                    error(radius->column, "radius " + num(radius->value) + " m is below the minimum of " +
                                              num(limits_.min_radius_m) + " m; use TURN to turn in place");
                    ok = false;
                }
                c.radius_m = radius->value;
            }
        } else if (keyword == "turn") {
            reject_unknown({"heading", "by"}, "TURN");
            const Arg* heading = find("heading");
            const Arg* by = find("by");
            if (heading && by) {
                error(by->column, "TURN takes heading= or by=, not both");
                return std::nullopt;
            }
            if (!heading && !by) {
                if (ok && std::find(present.begin(), present.end(), "heading") == present.end() &&
                    std::find(present.begin(), present.end(), "by") == present.end())
                    error(tokens[0].column, "TURN needs heading=<degrees> or by=<degrees>");
                return std::nullopt;
            }
            const Arg* a = heading ? heading : by;
            if (std::abs(a->value) > limits_.max_turn_deg) {
                error(a->column, "turn of " + num(a->value) + " degrees is beyond the " +
                                     num(limits_.max_turn_deg) + " degree limit");
                ok = false;
            }
            c.kind = Command::Kind::Turn;
            c.turn_absolute = heading != nullptr;
            c.turn_rad = a->value * kPi / 180.0;
        } else {
            error(tokens[0].column, "unknown command '" + std::string(tokens[0].text) + "' (expected ARC or TURN)");
            return std::nullopt;
        }
        if (!ok) return std::nullopt;
        return c;
    }

private:
    static constexpr double kPi = 3.14159265358979323846;

    static std::string num(double v) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%g", v);
        return buf;
    }

    std::vector<Token> tokenize() {
        std::vector<Token> out;
        size_t i = 0;
        const size_t n = line_.size();
        while (i < n) {
            const char ch = line_[i];
            if (ch == '#') break;
            if (std::isspace(static_cast<unsigned char>(ch))) {
                ++i;
                continue;
            }
            size_t j = i;
            while (j < n && line_[j] != '#' && !std::isspace(static_cast<unsigned char>(line_[j]))) ++j;
            // Allow "key = value" with spaces around '=' by joining the pieces.
            Token t{line_.substr(i, j - i), int(i) + 1};
            out.push_back(t);
            i = j;
        }
        // Join "key", "=", "value" / "key=", "value" / "key", "=value".
        std::vector<Token> joined;
        for (size_t k = 0; k < out.size(); ++k) {
            Token t = out[k];
            auto glue = [&](size_t next) {
                const size_t start = size_t(t.column - 1);
                const size_t end = size_t(out[next].column - 1) + out[next].text.size();
                joined_storage_.push_back(std::string());
                std::string& s = joined_storage_.back();
                for (size_t p = start; p < end; ++p)
                    if (!std::isspace(static_cast<unsigned char>(line_[p]))) s += line_[p];
                t.text = s;
            };
            if (k + 1 < out.size() && (out[k + 1].text.front() == '=' || t.text.back() == '=') && k > 0) {
                size_t last = k + 1;
                if (out[k + 1].text == "=" && k + 2 < out.size()) last = k + 2;
                glue(last);
                k = last;
            }
            joined.push_back(t);
        }
        return joined;
    }

    void error(int column, std::string message) {
        errors_.push_back({file_, line_no_, column, "", std::move(message)});
    }

    std::string_view line_;
    int line_no_;
    const std::string& file_;
    const SequenceLimits& limits_;
    std::vector<Diagnostic>& errors_;
    std::vector<Diagnostic>& warnings_;
    std::deque<std::string> joined_storage_;  // stable addresses for string_views
};

}  // namespace

Loaded<Sequence> parse_sequence(std::string_view text, const std::string& file, const SequenceLimits& limits) {
    Loaded<Sequence> out;
    Sequence seq;
    int line_no = 0;
    size_t pos = 0;
    // A UTF-8 byte-order mark is tolerated.
    if (text.substr(0, 3) == "\xEF\xBB\xBF") pos = 3;
    // Lines end at LF (a CRLF's CR is dropped below); a file with CRs and no
    // LF at all (classic Mac OS) ends its lines at CR.
    const char eol = text.find('\n') == std::string_view::npos && text.find('\r') != std::string_view::npos ? '\r' : '\n';
    while (pos <= text.size()) {
        size_t end = text.find(eol, pos);
        if (end == std::string_view::npos) end = text.size();
        std::string_view line = text.substr(pos, end - pos);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        ++line_no;
        if (line.find('\0') != std::string_view::npos) {
            out.errors.push_back({file, line_no, int(line.find('\0')) + 1, "",
                                  "unexpected NUL byte: is this a text .seq file?"});
            break;
        }
        LineParser lp(line, line_no, file, limits, out.errors, out.warnings);
        if (auto c = lp.parse()) {
            if (seq.commands.size() >= limits.max_commands) {
                out.errors.push_back({file, line_no, 1, "",
                                      "more than " + std::to_string(limits.max_commands) +
                                          " commands; split the sequence"});
                break;
            }
            seq.commands.push_back(*c);
            int col = 1;
            while (col <= int(line.size()) && std::isspace(static_cast<unsigned char>(line[col - 1]))) ++col;
            seq.locations.push_back({line_no, col});
            std::string_view body = line.substr(0, line.find('#'));
            while (!body.empty() && std::isspace(static_cast<unsigned char>(body.back()))) body.remove_suffix(1);
            body.remove_prefix(std::min(body.size(), size_t(col - 1)));
            seq.text.emplace_back(body);
        }
        if (out.errors.size() > 50) {
            out.errors.push_back({file, line_no, 0, "", "too many errors; stopping"});
            break;
        }
        if (end == text.size()) break;
        pos = end + 1;
    }
    if (out.errors.empty() && seq.commands.empty())
        out.errors.push_back({file, 0, 0, "", "the sequence holds no ARC or TURN command"});
    if (out.errors.empty()) out.value = std::move(seq);
    return out;
}

namespace {

std::string shortest(double v) {
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

// Degrees the parser turns into exactly `rad` (it computes deg * pi / 180),
// the shortest such decimal among the doubles next to rad * 180 / pi.
std::string turn_degrees(double rad) {
    constexpr double kPi = 3.14159265358979323846;
    const double d0 = rad * 180.0 / kPi;
    std::string best;
    double lo = d0, hi = d0;
    for (int k = 0; k < 8; ++k) {
        for (double d : {lo, hi}) {
            if (d * kPi / 180.0 != rad) continue;
            std::string t = shortest(d);
            if (best.empty() || t.size() < best.size()) best = std::move(t);
        }
        lo = std::nextafter(lo, -HUGE_VAL);
        hi = std::nextafter(hi, HUGE_VAL);
    }
    return best.empty() ? shortest(d0) : best;  // not reachable from text: the nearest degrees
}

}  // namespace

std::string canonical_text(const Command& c) {
    if (c.kind == Command::Kind::Arc)
        return std::isfinite(c.radius_m) ? "ARC length=" + shortest(c.length_m) + " radius=" + shortest(c.radius_m)
                                         : "ARC length=" + shortest(c.length_m);
    return std::string("TURN ") + (c.turn_absolute ? "heading=" : "by=") + turn_degrees(c.turn_rad);
}

std::string to_seq_text(const std::vector<Command>& commands) {
    std::string out;
    for (const Command& c : commands) out += canonical_text(c) + "\n";
    return out;
}

namespace {

bool same_command_bits(const Command& a, const Command& b) {
    return a.kind == b.kind && a.turn_absolute == b.turn_absolute && a.turn_rad == b.turn_rad &&
           a.length_m == b.length_m && a.radius_m == b.radius_m;
}

}  // namespace

namespace {
// A .seq text's lines, without their '\n' (a last empty one dropped).
std::vector<std::string_view> source_lines(std::string_view source) {
    std::vector<std::string_view> lines;
    for (size_t b = 0; b <= source.size();) {
        size_t e = source.find('\n', b);
        if (e == std::string_view::npos) e = source.size();
        lines.push_back(source.substr(b, e - b));
        b = e + 1;
    }
    if (!lines.empty() && lines.back().empty()) lines.pop_back();
    return lines;
}
}  // namespace

std::string to_seq_text_keeping(std::string_view source, const Sequence& was, const std::vector<Command>& now) {
    const size_t n = was.commands.size(), m = now.size();
    if (was.locations.size() != n) return to_seq_text(now);
    if (n == 0) {  // only comments (a header), or nothing: kept, then the commands
        std::string out;
        for (size_t b = 0; b < source.size();) {
            size_t e = source.find('\n', b);
            if (e == std::string_view::npos) e = source.size();
            std::string_view t = source.substr(b, e - b);
            if (!t.empty() && t.back() == '\r') t.remove_suffix(1);
            out += std::string(t) + "\n";
            b = e + 1;
        }
        return out + to_seq_text(now);
    }
    // The source's lines (1-based line numbers, as the parser counts them).
    const std::vector<std::string_view> lines = source_lines(source);
    auto line_of = [&](size_t k) { return size_t(std::max(1, was.locations[k].line)); };
    // Longest common subsequence of the old and new commands.
    if (n * m > 4'000'000) return to_seq_text(now);  // a huge sequence: not worth the table
    std::vector<uint32_t> L((n + 1) * (m + 1), 0);
    auto at = [&](size_t i, size_t j) -> uint32_t& { return L[i * (m + 1) + j]; };
    for (size_t i = n; i-- > 0;)
        for (size_t j = m; j-- > 0;)
            at(i, j) = same_command_bits(was.commands[i], now[j]) ? at(i + 1, j + 1) + 1
                                                                 : std::max(at(i + 1, j), at(i, j + 1));
    std::string out;
    auto emit_lines = [&](size_t from, size_t to) {  // lines [from, to), 1-based
        for (size_t l = from; l < to && l <= lines.size(); ++l) {
            std::string_view t = lines[l - 1];
            if (!t.empty() && t.back() == '\r') t.remove_suffix(1);
            out += std::string(t) + "\n";
        }
    };
    emit_lines(1, line_of(0));  // the header
    size_t i = 0, j = 0;
    // A command deleted just before one is inserted is one edited in place:
    // its comments (the lines above it, its own '#') go to the new text.
    std::string pending_above, pending_own;
    while (j < m) {
        if (i < n && same_command_bits(was.commands[i], now[j])) {
            if (i > 0) emit_lines(line_of(i - 1) + 1, line_of(i));  // its comments
            emit_lines(line_of(i), line_of(i) + 1);
            pending_above.clear();
            pending_own.clear();
            ++i, ++j;
        } else if (i < n && at(i + 1, j) >= at(i, j + 1)) {
            // Deleted (its comments with it, unless a command takes its place).
            const size_t before = out.size();
            if (i > 0) emit_lines(line_of(i - 1) + 1, line_of(i));
            pending_above = out.substr(before);
            out.resize(before);
            const size_t l = line_of(i);
            pending_own.clear();
            if (l <= lines.size())
                if (const size_t hash = lines[l - 1].find('#'); hash != std::string_view::npos) {
                    std::string_view c = lines[l - 1].substr(hash);
                    if (!c.empty() && c.back() == '\r') c.remove_suffix(1);
                    pending_own = std::string(c);
                }
            ++i;
        } else {
            out += pending_above + canonical_text(now[j++]) + (pending_own.empty() ? "" : "  " + pending_own) + "\n";
            pending_above.clear();
            pending_own.clear();
        }
    }
    emit_lines(line_of(n - 1) + 1, lines.size() + 1);  // what follows the last command
    const Loaded<Sequence> back = parse_sequence(out, "");
    bool same = back.ok() && back.value->commands.size() == m;
    for (size_t k = 0; same && k < m; ++k) same = same_command_bits(back.value->commands[k], now[k]);
    return same ? out : to_seq_text(now);
}

std::string to_seq_text_keeping(std::string_view source, const Sequence& was, const std::vector<Command>& now,
                                const std::vector<int>& origin) {
    const size_t n = was.commands.size(), m = now.size();
    bool fits = origin.size() == m && was.locations.size() == n && n > 0;
    std::vector<bool> taken(n, false);
    for (size_t j = 0; fits && j < m; ++j) {
        const int k = origin[j];
        if (k < -1 || k >= int(n) || (k >= 0 && taken[size_t(k)])) fits = false;
        else if (k >= 0) taken[size_t(k)] = true;
    }
    if (!fits) return to_seq_text_keeping(source, was, now);
    const std::vector<std::string_view> lines = source_lines(source);  // 1-based line numbers, as the parser counts them
    auto line_of = [&](size_t k) { return size_t(std::max(1, was.locations[k].line)); };
    auto text_of = [&](size_t l) {  // line l without its '\r'
        std::string_view t = l >= 1 && l <= lines.size() ? lines[l - 1] : std::string_view();
        if (!t.empty() && t.back() == '\r') t.remove_suffix(1);
        return std::string(t);
    };
    std::string out;
    auto emit_lines = [&](size_t from, size_t to) {  // lines [from, to), 1-based
        for (size_t l = from; l < to && l <= lines.size(); ++l) out += text_of(l) + "\n";
    };
    emit_lines(1, line_of(0));  // the header stays at the top
    for (size_t j = 0; j < m; ++j) {
        const int k = origin[j];
        if (k < 0) {
            out += canonical_text(now[j]) + "\n";
            continue;
        }
        const size_t i = size_t(k), l = line_of(i);
        if (i > 0) emit_lines(line_of(i - 1) + 1, l);  // the comment and blank lines above it
        if (same_command_bits(was.commands[i], now[j])) {
            emit_lines(l, l + 1);  // as written
        } else {  // edited: its canonical text, with its own comment
            const std::string t = text_of(l);
            const size_t hash = t.find('#');
            out += canonical_text(now[j]) + (hash == std::string::npos ? "" : "  " + t.substr(hash)) + "\n";
        }
    }
    emit_lines(line_of(n - 1) + 1, lines.size() + 1);  // what follows the last command
    const Loaded<Sequence> back = parse_sequence(out, "");
    bool same = back.ok() && back.value->commands.size() == m;
    for (size_t k = 0; same && k < m; ++k) same = same_command_bits(back.value->commands[k], now[k]);
    return same ? out : to_seq_text(now);
}

}  // namespace traverse
