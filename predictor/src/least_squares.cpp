#include "telementor/predictor/least_squares.hpp"

namespace telementor::predictor {

double ls_velocity_uniform(std::span<const double> newest_first, double T_s) noexcept {
  if (newest_first.size() < 2) return 0.0;
  return detail::eq_a9_slope<double>(newest_first.size(), T_s,
                                     [newest_first](std::size_t i) { return newest_first[i]; });
}

double ls_velocity(std::span<const double> t_s, std::span<const double> y) noexcept {
  const std::size_t m = t_s.size() < y.size() ? t_s.size() : y.size();
  if (m < 2) return 0.0;
  return detail::centred_ls_slope<double>(
      m, [t_s](std::size_t i) { return t_s[i]; }, [y](std::size_t i) { return y[i]; });
}

}  // namespace telementor::predictor
