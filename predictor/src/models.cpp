// The models are header-only (inline, fixed-size); this unit compiles the header on its
// own so a missing include or a warning shows up in the library build, not only in users.
#include "telementor/predictor/models.hpp"
#include "telementor/predictor/ud.hpp"
#include "telementor/predictor/covariance_kf.hpp"

namespace telementor::predictor {
template class CovarianceKalmanFilter<3>;
template class CovarianceKalmanFilter<4>;
}  // namespace telementor::predictor
