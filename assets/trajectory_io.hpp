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

}  // namespace traverse
