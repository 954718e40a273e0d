#include "telementor/error.hpp"
#include "telementor/link/link_stats.hpp"

#include <bit>
#include <cmath>
#include <stdexcept>

namespace telementor::link {

SlidingWindow::SlidingWindow(std::size_t capacity) : values_(capacity, 0), scratch_(capacity, 0) {
  if (capacity == 0) throw InvalidArgument("SlidingWindow capacity must be > 0");
}

void SlidingWindow::add(core::Nanos value) noexcept {
  values_[next_] = value.count();
  next_ = (next_ + 1) % values_.size();
  size_ = std::min(size_ + 1, values_.size());
}

void SlidingWindow::clear() noexcept { next_ = size_ = 0; }

core::Nanos SlidingWindow::quantile(double q) const noexcept {
  if (size_ == 0) return core::Nanos{0};
  q = std::clamp(q, 0.0, 1.0);
  // The window's live values are the first size_ entries until it wraps, then all of them.
  std::copy_n(values_.begin(), size_, scratch_.begin());
  const auto rank = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(q * static_cast<double>(size_))));
  auto nth = scratch_.begin() + static_cast<std::ptrdiff_t>(rank - 1);
  std::nth_element(scratch_.begin(), nth, scratch_.begin() + static_cast<std::ptrdiff_t>(size_));
  return core::Nanos{*nth};
}

void InterarrivalJitter::add(core::Nanos send_time, core::Nanos arrival_time) noexcept {
  const std::int64_t transit = (arrival_time - send_time).count();
  if (have_previous_) {
    const double d = std::abs(static_cast<double>(transit - previous_transit_));
    jitter_ns_ += (d - jitter_ns_) / 16.0;
  }
  previous_transit_ = transit;
  have_previous_ = true;
}

int PlayoutStarvation::starved() const noexcept {
  const std::uint64_t mask = frames_ >= kFrames ? ~std::uint64_t{0} : (std::uint64_t{1} << frames_) - 1;
  return std::popcount(bits_ & mask);
}

}  // namespace telementor::link
