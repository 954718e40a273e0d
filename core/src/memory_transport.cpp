#include "telementor/core/memory_transport.hpp"

#include <algorithm>
#include <atomic>
#include <cstring>

namespace telementor::core {

// A single-producer single-consumer ring of fixed-size slots.
struct MemoryTransport::Ring {
  struct Slot {
    std::array<std::byte, kMaxDatagramBytes> data;
    std::size_t size = 0;
    Endpoint from;
    Nanos time{0};
  };
  explicit Ring(std::size_t capacity) : slots(capacity + 1) {}
  std::vector<Slot> slots;
  std::atomic<std::size_t> head{0};  // next slot to read
  std::atomic<std::size_t> tail{0};  // next slot to write
};

MemoryTransport::MemoryTransport(const Clock& clock, std::shared_ptr<Ring> rx, std::shared_ptr<Ring> tx,
                                 Endpoint local) noexcept
    : clock_(clock), rx_(std::move(rx)), tx_(std::move(tx)), local_(local) {}

MemoryTransport::~MemoryTransport() = default;

std::pair<std::unique_ptr<MemoryTransport>, std::unique_ptr<MemoryTransport>> MemoryTransport::make_pair(
    const Clock& clock, std::size_t capacity, Endpoint a, Endpoint b) {
  auto a_to_b = std::make_shared<Ring>(capacity);
  auto b_to_a = std::make_shared<Ring>(capacity);
  return {std::make_unique<MemoryTransport>(clock, b_to_a, a_to_b, a),
          std::make_unique<MemoryTransport>(clock, a_to_b, b_to_a, b)};
}

std::error_code MemoryTransport::send(std::span<const std::byte> payload) noexcept {
  if (payload.size() > kMaxDatagramBytes) return TransportErrc::too_large;
  Ring& r = *tx_;
  const std::size_t tail = r.tail.load(std::memory_order_relaxed);
  const std::size_t next = (tail + 1) % r.slots.size();
  if (next == r.head.load(std::memory_order_acquire)) {
    ++overflows_;
    return TransportErrc::would_block;
  }
  Ring::Slot& s = r.slots[tail];
  // An empty span may carry a null pointer, which memcpy must never see.
  if (!payload.empty()) std::memcpy(s.data.data(), payload.data(), payload.size());
  s.size = payload.size();
  s.from = local_;
  s.time = clock_.now();
  r.tail.store(next, std::memory_order_release);
  return {};
}

std::error_code MemoryTransport::receive(std::span<std::byte> buffer, DatagramInfo& info) noexcept {
  Ring& r = *rx_;
  const std::size_t head = r.head.load(std::memory_order_relaxed);
  if (head == r.tail.load(std::memory_order_acquire)) return TransportErrc::would_block;
  const Ring::Slot& s = r.slots[head];
  const std::size_t n = std::min(buffer.size(), s.size);
  if (n > 0) std::memcpy(buffer.data(), s.data.data(), n);
  info.size = n;
  info.truncated = n < s.size;
  info.from = s.from;
  info.rx_time = clock_.now();
  r.head.store((head + 1) % r.slots.size(), std::memory_order_release);
  return {};
}

}  // namespace telementor::core
