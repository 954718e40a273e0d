#include "telementor/link/stack.hpp"

#include "telementor/error.hpp"

namespace telementor::link {

namespace {

security::AuthenticatorConfig authenticator_config(const LinkStackOptions& o) {
  const StackAuthentication& a = *o.authentication;
  const core::Role peer = core::peer_of(o.role);
  if (peer == core::Role::unspecified) {
    throw InvalidArgument("link stack: authentication needs a mentor or a trainee role, got " +
                          std::string(core::to_string(o.role)));
  }
  security::AuthenticatorConfig c;
  c.session_id = a.session_id;
  c.local_id = static_cast<std::uint8_t>(o.role);
  c.peer_id = static_cast<std::uint8_t>(peer);
  c.key_id = a.key_id;
  c.peer = a.peer ? a.peer : (o.udp ? o.udp->peer : std::nullopt);
  c.initial_sequence = a.initial_sequence;
  return c;
}

}  // namespace

LinkStack::LinkStack(const LinkStackOptions& o, const core::Clock& clock) {
  if (o.udp.has_value() == (o.wire != nullptr)) {
    throw InvalidArgument("link stack: give exactly one wire (a UDP socket to open or a transport to borrow)");
  }
  if (o.udp) {
    udp_ = std::make_unique<AsioUdpTransport>(*o.udp, clock);
    top_ = udp_.get();
  } else {
    top_ = o.wire;
  }
  if (o.netem) {
    netem_ = std::make_unique<netem::NetemTransport>(*top_, *o.netem, o.netem_seed, clock, o.netem_queue_capacity,
                                                     o.netem_log_capacity);
    top_ = netem_.get();
  }
  if (o.authentication) {
    auth_ = std::make_unique<security::Authenticator>(o.authentication->key, authenticator_config(o));
    secure_ = std::make_unique<security::AuthenticatedTransport>(*top_, *auth_);
    top_ = secure_.get();
  }
}

LinkStack::~LinkStack() = default;

LinkStackCounters LinkStack::counters() const noexcept {
  LinkStackCounters c;
  if (udp_) c.udp = udp_->counters();
  if (netem_) c.netem = netem_->tally();
  if (auth_) c.security = auth_->counters();
  return c;
}

StackAuthentication generated_authentication(std::uint32_t session_id) {
  StackAuthentication a;
  a.key = security::SessionKey::generate();
  a.session_id = session_id;
  return a;
}

}  // namespace telementor::link
