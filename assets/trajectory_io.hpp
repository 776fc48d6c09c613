// Rehearsal outputs: trajectory.csv (telemetry columns plus suspension, wheel
// contacts and flags) and summary.json (../shared/spec/cli.md).
#pragma once

#include "assets/json_util.hpp"
#include "assets/scenario_io.hpp"
#include "sim/rehearsal.hpp"

#include <string>
#include <vector>

namespace traverse {

// Writes the trajectory; returns "" or an error sentence.
std::string write_trajectory_csv(const std::string& path, const Rehearsal& r, FrameConvention frame);
std::string trajectory_csv(const Rehearsal& r, FrameConvention frame);

Json summary_json(const Rehearsal& r, FrameConvention frame);
// An event's message with its position written in the given frame.
std::string event_text(const Event& e, FrameConvention frame);
std::string write_text_file(const std::string& path, const std::string& text);

// Why a file (or, with folder, a folder) at `path` cannot be written, before
// any work is done: a parent that is a file, a folder that is not writable,
// the path itself a folder (or a file, for a folder). "" when it can be, as
// far as can be told (missing folders are made by the writers).
std::string output_path_problem(const std::string& path, bool folder = false);

// Writes files so that a failed save leaves what was there. Each text goes to
// a temporary file in its target's folder (written, flushed to disk, closed,
// every step checked); only when all of them are written are they renamed
// over their targets (rename is atomic within a folder), so a save of several
// files (a scenario with its sequence, zones and model) replaces all or none.
// Temporaries not committed are removed. A target that is a symbolic link is
// written where the link points (a dangling one too); a target's permissions
// are kept. Where the folder refuses a temporary or the rename (a folder one
// may not write, another user's file in a sticky folder, a file mounted on
// its own) but the file itself is writable, it is written in place, as a
// plain write would, without an error.
class StagedWrite {
public:
    StagedWrite() = default;
    StagedWrite(const StagedWrite&) = delete;
    StagedWrite& operator=(const StagedWrite&) = delete;
    ~StagedWrite();
    // Writes `text` to a temporary beside `path`; false with error() set when it cannot.
    bool add(const std::string& path, const std::string& text);
    // Renames every temporary over its target; false with error() set (and the
    // files that were already replaced named) when one cannot be.
    bool commit();
    const std::string& error() const { return error_; }

private:
    struct File {
        std::string target, temp;  // temp "": written in place when committed (no temporary could be made)
        std::string text;
    };
    std::vector<File> files_;
    std::string error_;
};

// One file written as StagedWrite does; "" or an error sentence naming the file.
std::string write_text_file_atomic(const std::string& path, const std::string& text);

}  // namespace traverse
