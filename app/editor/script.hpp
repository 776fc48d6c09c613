// Editor scripts (../shared/spec/editor-script.md): one action a line, parsed
// into the session's typed actions, `expect` checks, `wait` and `screenshot`,
// and run against a Session by the same code in the headless editor, the
// window (--script) and the tests. Parsing checks the whole file first, so a
// typo on the last line stops the script before anything has run.
#pragma once

#include "app/editor/session.hpp"
#include "assets/diagnostics.hpp"

#include <cstdio>
#include <string>
#include <vector>

namespace traverse::editor {

struct Expectation {
    enum class Kind { Commands, End, Yaw, Violation, Clean, Error, Rms, Candidate };
    Kind kind = Kind::Clean;
    double a = 0, b = 0, tol = 0;  // commands: a; end: (a, b) within tol m; yaw: a degrees within tol
    std::string code;              // violation; candidate: the effect a diagnosis ranks first
};

struct Screenshot {
    std::string path;              // resolved
    int width_px = 0, height_px = 0;  // 0: the window's size
    bool viewport_only = false;    // the 3-D view alone, else the whole window
};

struct ScriptStep {
    enum class Type { Do, Expect, Wait, Screenshot, Print };
    Type type = Type::Do;
    int line = 0;
    std::string source;            // the line as written (trimmed)
    Action action;
    Expectation expect;
    Screenshot shot;
};

// Parses a script; paths are resolved against `base_dir` (the script's folder).
// Errors carry file, line and column.
Loaded<std::vector<ScriptStep>> parse_script(const std::string& text, const std::string& file,
                                             const std::string& base_dir);

// What the script needs from the editor around the session: pictures, and a
// chance to draw after each action (the window shows the script running).
class ScriptHost {
public:
    virtual ~ScriptHost() = default;
    virtual std::string screenshot(const Screenshot& shot) = 0;  // "" or an error sentence
    virtual void after_step() {}
};

// Runs the steps in order. Returns the exit code of the spec: 0 all done,
// 1 a failed expect or a failed action not followed by `expect error`.
// Messages go to `err` as "FILE:LINE: ...".
int run_script(Session& session, const std::vector<ScriptStep>& steps, const std::string& file, ScriptHost* host,
               std::FILE* err);

// What `print` writes: the end pose, the command count, the stops and
// violations, and the RMS error against the telemetry when there is some.
std::string session_summary(const Session& session);

// The check of one expectation against the session (after wait()); "" when
// it holds, else "expected ..., found ...".
std::string check_expectation(const Session& session, const Expectation& e);

}  // namespace traverse::editor
