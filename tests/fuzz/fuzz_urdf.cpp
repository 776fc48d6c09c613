// libFuzzer target for the urdf reader (see targets.hpp and README.md).
#include "tests/fuzz/targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (!traverse::fuzz::urdf(data, size).consistent()) __builtin_trap();  // neither a value nor an error
    return 0;
}
