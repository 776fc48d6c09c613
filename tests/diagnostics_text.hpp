// A reader's diagnostics as text, for the tests' failure messages and for
// looking for a phrase in them (one "file:line:col: message" per line).
#pragma once

#include "assets/diagnostics.hpp"

#include <string>
#include <vector>

namespace traverse::testing_text {

inline std::string all(const std::vector<Diagnostic>& ds) {
    std::string s;
    for (const Diagnostic& d : ds) s += format(d) + "\n";
    return s;
}

// Whether that text contains `needle` (a needle ending in "\n" matches only
// at the end of a diagnostic).
inline bool has(const std::vector<Diagnostic>& ds, const std::string& needle) {
    return all(ds).find(needle) != std::string::npos;
}

}  // namespace traverse::testing_text
