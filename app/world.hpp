// Wiring: loads everything a scenario names (terrain, rover, sequence, zones)
// through the readers in assets/ and sequence/, and reports every problem.
#pragma once

#include "assets/scenario_io.hpp"
#include "sim/rehearsal.hpp"
#include "sequence/parser.hpp"
#include "sim/rover_model.hpp"
#include "sim/terrain.hpp"

#include <optional>
#include <string>
#include <vector>

namespace traverse {

struct World {
    Scenario scenario;
    std::optional<Terrain> terrain;
    RoverModel rover;
    Sequence sequence;
    std::vector<Zone> keepout;
    std::vector<Zone> keepin;  // keep-in corridors (scenario "keepin"), for traverse check
};

struct WorldOptions {
    FrameConvention frame = FrameConvention::Site;
    bool quiet = false;
    // The verb draws the rover (render, rehearse's picture). When it does
    // not (check, export), a visual mesh that is missing is not said, and
    // what the importer assumed is one line.
    bool draws = true;
};

// Loads the world, returning every problem as a value (the editor shows them).
Loaded<World> load_world_diagnosed(const std::string& scenario_path, const WorldOptions& options);
// Loads the world; on failure prints the diagnostics to stderr and returns nullopt.
std::optional<World> load_world(const std::string& scenario_path, const WorldOptions& options);

void print_diagnostics(const std::vector<Diagnostic>& diags, const char* prefix = "error");

// Prints the rehearsal's warnings, violations and stops for a driver:
// "violation: command 3 of 7 (drive.seq:5: ARC length=5): message".
// Returns true when there was a violation or a stop (exit code 1).
bool report_events(const Rehearsal& r, const World& w, FrameConvention frame);

// A terminal progress line on stderr (nothing when quiet or not a terminal).
class Progress {
public:
    Progress(std::string label, bool quiet);
    ~Progress();
    void update(double fraction);
    void done();

private:
    std::string label_;
    bool enabled_;
    int last_percent_ = -1;
};

}  // namespace traverse
