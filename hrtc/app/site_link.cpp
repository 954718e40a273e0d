#include "site_link.hpp"

#include <stdexcept>

namespace telementor::hrtc {

namespace {

class SoloLink final : public SiteLink {
 public:
  RemoteLink& remote_link() noexcept override { return link_; }
  void start() override {}
  void stop() noexcept override {}
  [[nodiscard]] LinkStatus status() const noexcept override { return LinkStatus::down; }

 private:
  NullLink link_;
};

}  // namespace

std::unique_ptr<SiteLink> make_site_link(const HrtcConfig& config, const Clock& clock, bool solo) {
  (void)clock;
  auto link = std::make_unique<SoloLink>();
  link->remote_link().set_method(config.predictor.config.method);
  if (solo) return link;
  throw std::runtime_error("this build has no haptic channel yet (telementor::link); run with --solo");
}

}  // namespace telementor::hrtc
