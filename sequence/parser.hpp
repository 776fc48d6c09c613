// The command language of `.seq` files (../shared/spec/formats.md): one
// command a line, `#` comments, case-insensitive keywords.
//
//   ARC length=3.0 [radius=5.0]     TURN heading=90 | TURN by=-45
//
// Parsed from text the app hands in; errors carry line and column.
#pragma once

#include "assets/diagnostics.hpp"
#include "sim/motion.hpp"

#include <string>
#include <string_view>
#include <vector>

namespace traverse {

struct SourceLocation {
    int line = 0;
    int column = 0;
};

struct Sequence {
    std::vector<Command> commands;
    std::vector<SourceLocation> locations;  // where each command was written
    std::vector<std::string> text;          // each command's source line, trimmed
};

// Limits that keep a sequence within what a rover could be asked to do.
struct SequenceLimits {
    size_t max_commands = 100'000;
    double max_arc_m = 1000.0;        // one ARC; a MER sol drive is tens of metres
    double min_radius_m = 0.05;
    double max_turn_deg = 3600.0;
};

// `file` names the source in diagnostics.
Loaded<Sequence> parse_sequence(std::string_view text, const std::string& file,
                                const SequenceLimits& limits = {});

// Writes commands back as `.seq` text (round-trips through parse_sequence).
std::string to_seq_text(const std::vector<Command>& commands);

// Writes `now` as .seq text keeping what the driver wrote in `source` (the
// text `was` was parsed from): the lines before the first command, comment
// and blank lines before a command (they go with it), each command's line
// as written (its own `#` comment too) while the command is still in `now`
// (matched in order: the longest common subsequence), and the lines after
// the last. New or changed commands get their canonical text; a deleted
// command's lines go with it. The text parses back to `now` bit for bit
// (checked; failing that, the canonical text of `now`).
std::string to_seq_text_keeping(std::string_view source, const Sequence& was, const std::vector<Command>& now);

// The same, when the caller knows which command is which: origin[j] is the
// index in `was` of the command now[j] came from (moved or edited, it is
// still that command), or -1 for a new one. Each command keeps its own
// comments (the lines above it and its `#`) wherever it moves; a new command
// takes none; a deleted command's go with it. An origin that does not fit
// (the wrong size, out of range, repeated) falls back to the matching above.
std::string to_seq_text_keeping(std::string_view source, const Sequence& was, const std::vector<Command>& now,
                                const std::vector<int>& origin);

// A command's canonical text: the keyword in capitals, parameters in a fixed
// order, numbers in their shortest form that parses back to the same double
// ("ARC length=2.5 radius=-4", "TURN by=-30"), so parsing the canonical text
// gives the command bit for bit. A TURN is kept in radians; its degrees are
// the shortest decimal whose conversion gives those radians back (a turn
// parsed from text always has one: the degrees it was written in).
std::string canonical_text(const Command& command);

}  // namespace traverse
