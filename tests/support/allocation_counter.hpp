#pragma once
// Replaces the global operator new/delete of a test binary to count heap allocations, in
// total and per thread (Drake's LimitMalloc idea). Include from exactly one .cpp of the
// binary; each *_test.cpp here is its own executable, so nothing else is touched.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

namespace telementor::test {
inline std::atomic<std::uint64_t> g_allocations{0};   ///< every thread
inline std::atomic<std::uint64_t> g_frees{0};         ///< every thread
inline thread_local std::uint64_t t_allocations = 0;  ///< the calling thread

/// A counting window: allocations and frees (all threads) made while it is alive.
class LimitMalloc {
 public:
  LimitMalloc() noexcept : allocations_at_start_(g_allocations.load()), frees_at_start_(g_frees.load()) {}
  [[nodiscard]] std::uint64_t allocations() const noexcept { return g_allocations.load() - allocations_at_start_; }
  [[nodiscard]] std::uint64_t frees() const noexcept { return g_frees.load() - frees_at_start_; }

 private:
  std::uint64_t allocations_at_start_;
  std::uint64_t frees_at_start_;
};

inline void* counted_alloc(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  ++t_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
inline void counted_free(void* p) noexcept {
  if (p != nullptr) g_frees.fetch_add(1, std::memory_order_relaxed);
  std::free(p);
}
}  // namespace telementor::test

void* operator new(std::size_t n) { return telementor::test::counted_alloc(n); }
void* operator new[](std::size_t n) { return telementor::test::counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return telementor::test::counted_alloc(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return telementor::test::counted_alloc(n);
  } catch (...) {
    return nullptr;
  }
}
// GCC cannot see that these pair with the malloc-based operator new above.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void operator delete(void* p) noexcept { telementor::test::counted_free(p); }
void operator delete[](void* p) noexcept { telementor::test::counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { telementor::test::counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { telementor::test::counted_free(p); }
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
