// Errors and warnings about input files, as values: the file, a location
// (line and column, or a JSON path) and a sentence saying what was expected.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace traverse {

struct Diagnostic {
    std::string file;
    int line = 0;        // 1-based; 0 = no line
    int column = 0;      // 1-based; 0 = no column
    std::string where;   // e.g. a JSON path "/start/x" when there is no line
    std::string message;
};

// "file:line:col: message" (parts that are unknown are left out).
std::string format(const Diagnostic& d);

// A reader's result: a value, or errors. Warnings may accompany a value.
template <typename T>
struct Loaded {
    std::optional<T> value;
    std::vector<Diagnostic> errors;
    std::vector<Diagnostic> warnings;
    bool ok() const { return value.has_value() && errors.empty(); }
};

}  // namespace traverse
