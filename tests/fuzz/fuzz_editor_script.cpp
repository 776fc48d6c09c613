// libFuzzer target for the editor's script reader (see targets.hpp and README.md).
#include "tests/fuzz/targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (!traverse::fuzz::editor_script(data, size).consistent()) __builtin_trap();  // no value and no error, or an error nowhere
    return 0;
}
