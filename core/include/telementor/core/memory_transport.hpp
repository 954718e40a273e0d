#pragma once
// Two transports joined back to back in memory: the "wire" for simulated-time tests and
// offline experiments. No sockets, no threads, no allocation after construction.

#include <memory>
#include <utility>
#include <vector>

#include "telementor/core/transport.hpp"

namespace telementor::core {

/// One end of an in-memory datagram pipe. Datagrams sent here appear, in order and at
/// once (stamped with the clock's now()), at the other end. A bounded ring of fixed-size
/// slots; when it is full send() returns would_block and counts the drop.
/// Thread-safety: as DatagramTransport (one sender, one receiver per direction), lock-free.
class MemoryTransport final : public DatagramTransport {
 public:
  /// Makes a connected pair; `capacity` datagrams may wait in each direction.
  static std::pair<std::unique_ptr<MemoryTransport>, std::unique_ptr<MemoryTransport>> make_pair(
      const Clock& clock, std::size_t capacity = 4096, Endpoint a = {0x7f000001, 40001},
      Endpoint b = {0x7f000001, 40002});

  std::error_code send(std::span<const std::byte> payload) noexcept override;
  std::error_code receive(std::span<std::byte> buffer, DatagramInfo& info) noexcept override;

  /// Datagrams refused because the peer's ring was full.
  [[nodiscard]] std::uint64_t overflows() const noexcept { return overflows_; }
  /// This end's own address (what the peer sees as `from`).
  [[nodiscard]] Endpoint local() const noexcept { return local_; }

  struct Ring;  // shared between the two ends; defined in the .cpp

  MemoryTransport(const Clock& clock, std::shared_ptr<Ring> rx, std::shared_ptr<Ring> tx, Endpoint local) noexcept;
  ~MemoryTransport() override;

 private:
  const Clock& clock_;
  std::shared_ptr<Ring> rx_;
  std::shared_ptr<Ring> tx_;
  Endpoint local_;
  std::uint64_t overflows_ = 0;
};

}  // namespace telementor::core
