// libFuzzer target for the editor's script reader (app/editor/script_parse.cpp):
// any text gives steps or errors, never both or neither, and every error
// points at a line of the text and a column of at least 1.
#include "app/editor/script.hpp"

#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    const auto r = traverse::editor::parse_script(text, "fuzz.txt", "/tmp");
    if (r.value.has_value() == !r.errors.empty()) __builtin_trap();  // neither a value nor an error, or both
    int lines = 1;
    for (char c : text) lines += c == '\n';
    for (const auto& e : r.errors)
        if (e.line < 1 || e.line > lines || e.column < 1) __builtin_trap();  // an error must say where
    return 0;
}
