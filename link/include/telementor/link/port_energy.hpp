#pragma once
// Energy books exchanged over the haptic link for time-domain passivity (hrtc/passivity.hpp).
//
// Each site sends, with every sample, the energy that has flowed INTO the network at its
// device port since its books were opened (per axis, mJ = N·mm, monotone non-decreasing),
// tagged with an epoch that names those books (a random number drawn when they are opened,
// so a restarted peer's books are never mistaken for the old ones).
//
// The receiver turns what arrives into its own monotone count of the remote input energy
// (RemoteEnergyBooks): within one epoch only increases of a value already seen are counted,
// so duplicates and reordered (older, smaller) samples add nothing and a lost sample's
// energy is counted when a later one arrives; a new epoch is taken as a baseline, not as an
// increase, so energy that was never seen arriving is never counted (the observer errs on
// the side of dissipating more, never less).
//
// Units: mJ (N·mm). Real-time safety: everything here is noexcept, fixed size, no heap.

#include <cstdint>

#include <Eigen/Core>

namespace telementor::link {

/// One site's input-energy book as it goes on the wire (HapticSample fields 40, 41).
struct PortEnergy {
  Eigen::Vector3d in_mj = Eigen::Vector3d::Zero();  ///< cumulative input energy per axis, mJ, >= 0
  std::uint64_t epoch = 0;                          ///< names the books; 0 = no books (field absent)
  [[nodiscard]] bool present() const noexcept { return epoch != 0; }
};

/// The receiver's count of the remote input energy that has actually arrived.
class RemoteEnergyBooks {
 public:
  /// One accepted sample's books. Values that are not finite or negative are ignored.
  void on_sample(const PortEnergy& e) noexcept {
    if (!e.present() || !e.in_mj.allFinite() || (e.in_mj.array() < 0.0).any()) return;
    ++samples_;
    if (e.epoch != epoch_) {
      // New books (first contact, or the peer restarted): a baseline. What the peer booked
      // before it is not known to have been seen here, so it is not counted.
      if (epoch_ != 0) ++epochs_;
      epoch_ = e.epoch;
      last_ = e.in_mj;
      return;
    }
    const Eigen::Vector3d step = (e.in_mj - last_).cwiseMax(0.0);
    received_mj_ += step;
    last_ = last_.cwiseMax(e.in_mj);
  }
  /// Remote input energy counted so far, per axis, mJ (monotone).
  [[nodiscard]] const Eigen::Vector3d& received_mj() const noexcept { return received_mj_; }
  /// Samples that carried books.
  [[nodiscard]] std::uint64_t samples() const noexcept { return samples_; }
  /// Times the peer's epoch changed after the first (peer restarts).
  [[nodiscard]] std::uint64_t epoch_changes() const noexcept { return epochs_; }

 private:
  Eigen::Vector3d received_mj_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d last_ = Eigen::Vector3d::Zero();
  std::uint64_t epoch_ = 0;
  std::uint64_t samples_ = 0;
  std::uint64_t epochs_ = 0;
};

}  // namespace telementor::link
