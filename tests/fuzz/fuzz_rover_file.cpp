// libFuzzer target for the rover file reader (see targets.hpp and README.md).
#include "tests/fuzz/targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (!traverse::fuzz::rover_file(data, size).consistent()) __builtin_trap();  // neither a value nor an error
    return 0;
}
