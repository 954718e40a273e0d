#pragma once
// FUZZ_CHECK: an invariant a harness asserts. A failure prints where and aborts, which
// libFuzzer reports as a crash (and saves the input) and the replay test reports as a failure.
// Independent of NDEBUG: fuzz invariants hold in release builds too.

#include <cstdio>
#include <cstdlib>

#define FUZZ_CHECK(cond)                                                          \
  do {                                                                            \
    if (!(cond)) {                                                                \
      std::fprintf(stderr, "%s:%d: FUZZ_CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                               \
    }                                                                             \
  } while (0)
