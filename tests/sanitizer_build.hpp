// Whether this is the sanitizer build of the suite (tools/test's second
// stage: ASan + UBSan at -O1), where the kinematics run 15-30 times slower
// than in the Release build. The few exhaustive tests that would take
// minutes there check fewer cases in it (each says which and why): the
// sanitizers look for memory errors and undefined behaviour, which the same
// code paths show on fewer cases, and the Release stage checks every case.
#pragma once

namespace traverse::testing_build {

#ifdef TRAVERSE_SANITIZED
inline constexpr bool kSanitizerBuild = true;
#else
inline constexpr bool kSanitizerBuild = false;
#endif

}  // namespace traverse::testing_build
