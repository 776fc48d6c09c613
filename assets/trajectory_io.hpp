// Rehearsal outputs: trajectory.csv (telemetry columns plus suspension, wheel
// contacts and flags) and summary.json (../shared/spec/cli.md).
#pragma once

#include "assets/json_util.hpp"
#include "assets/scenario_io.hpp"
#include "sim/rehearsal.hpp"

#include <string>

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

}  // namespace traverse
