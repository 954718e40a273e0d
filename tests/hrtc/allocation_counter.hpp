#pragma once
// Replaces the global operator new/delete of a test binary to count heap allocations, in
// total and per thread. Include from exactly one .cpp of the binary (each test here is one).
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

// These replacements pair operator new with malloc and delete with free by design; GCC's
// heuristic cannot see that once it inlines both into a caller.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace telementor::test {
inline std::atomic<std::uint64_t> g_allocations{0};   ///< every thread
inline thread_local std::uint64_t t_allocations = 0;  ///< the calling thread
}  // namespace telementor::test

void* operator new(std::size_t n) {
  telementor::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  ++telementor::test::t_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
