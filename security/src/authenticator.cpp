#include <sodium.h>

#include <chrono>
#include <cstring>
#include <stdexcept>
#include <string>

#include "telementor/error.hpp"
#include "telementor/security/authenticator.hpp"

namespace telementor::security {

static_assert(kTagBytes >= crypto_generichash_blake2b_BYTES_MIN && kTagBytes <= crypto_generichash_blake2b_BYTES_MAX);
static_assert(kKeyBytes >= crypto_generichash_blake2b_KEYBYTES_MIN && kKeyBytes <= crypto_generichash_blake2b_KEYBYTES_MAX);
static_assert(kTagBytes == 32);  // crypto_verify_32
static_assert(kKeyBytes >= crypto_kdf_BYTES_MIN && kKeyBytes <= crypto_kdf_BYTES_MAX);
static_assert(kKeyBytes == crypto_kdf_KEYBYTES);

namespace {

void init_sodium() {
  if (sodium_init() < 0) throw IoError("libsodium failed to initialise (sodium_init)");
}

// A MAC key per (session, sender): a datagram authenticated for one direction or session
// cannot verify in another, even if the header checks were bypassed.
std::array<std::uint8_t, kKeyBytes> derive(const SessionKey& master, std::uint32_t session, std::uint8_t sender) {
  std::array<std::uint8_t, kKeyBytes> sub{};
  const std::uint64_t subkey_id = (static_cast<std::uint64_t>(session) << 8) | sender;
  // Wire version 2 (keyed BLAKE2b) has its own context: no key ever MACs with both algorithms.
  static constexpr char kContext[crypto_kdf_CONTEXTBYTES] = {'t', 'm', 'h', 'a', 'p', 'b', '2', 'b'};
  if (crypto_kdf_derive_from_key(sub.data(), sub.size(), subkey_id, kContext, master.bytes().data()) != 0) {
    throw IoError("libsodium crypto_kdf_derive_from_key failed");
  }
  return sub;
}

void put_be32(std::byte* p, std::uint32_t v) noexcept {
  for (int i = 3; i >= 0; --i, v >>= 8) p[i] = static_cast<std::byte>(v & 0xff);
}
void put_be64(std::byte* p, std::uint64_t v) noexcept {
  for (int i = 7; i >= 0; --i, v >>= 8) p[i] = static_cast<std::byte>(v & 0xff);
}
std::uint32_t get_be32(const std::byte* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v = (v << 8) | std::to_integer<std::uint32_t>(p[i]);
  return v;
}
std::uint64_t get_be64(const std::byte* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | std::to_integer<std::uint64_t>(p[i]);
  return v;
}
const unsigned char* uc(const std::byte* p) noexcept { return reinterpret_cast<const unsigned char*>(p); }
unsigned char* uc(std::byte* p) noexcept { return reinterpret_cast<unsigned char*>(p); }

// The tag: keyed BLAKE2b-256 over the header and payload (docs/security.md, "Which MAC").
void tag_of(const std::byte* bytes, std::size_t n, const std::array<std::uint8_t, kKeyBytes>& key,
            unsigned char* tag) noexcept {
  (void)crypto_generichash_blake2b(tag, kTagBytes, uc(bytes), n, key.data(), key.size());
}

class SecurityCategory final : public std::error_category {
 public:
  const char* name() const noexcept override { return "telementor.security"; }
  std::string message(int ev) const override { return to_string(static_cast<SecurityStatus>(ev)); }
};

}  // namespace

// ---------------------------------------------------------------- SessionKey

SessionKey::~SessionKey() { sodium_memzero(bytes_.data(), bytes_.size()); }

SessionKey SessionKey::generate() {
  init_sodium();
  SessionKey k;
  randombytes_buf(k.bytes_.data(), k.bytes_.size());
  return k;
}

bool SessionKey::equals(const SessionKey& other) const noexcept {
  return sodium_memcmp(bytes_.data(), other.bytes_.data(), kKeyBytes) == 0;
}

// ---------------------------------------------------------------- status

const char* to_string(SecurityStatus s) noexcept {
  switch (s) {
    case SecurityStatus::ok: return "ok";
    case SecurityStatus::too_short: return "too_short";
    case SecurityStatus::bad_header: return "bad_header";
    case SecurityStatus::unknown_address: return "unknown_address";
    case SecurityStatus::wrong_sender: return "wrong_sender";
    case SecurityStatus::wrong_session: return "wrong_session";
    case SecurityStatus::unknown_key: return "unknown_key";
    case SecurityStatus::bad_mac: return "bad_mac";
    case SecurityStatus::replayed: return "replayed";
    case SecurityStatus::too_old: return "too_old";
    case SecurityStatus::truncated: return "truncated";
    case SecurityStatus::buffer_too_small: return "buffer_too_small";
    case SecurityStatus::payload_too_large: return "payload_too_large";
    case SecurityStatus::sequence_exhausted: return "sequence_exhausted";
  }
  return "unknown";
}

const std::error_category& security_category() noexcept {
  static const SecurityCategory category;
  return category;
}

std::uint64_t SecurityCounters::dropped() const noexcept {
  std::uint64_t n = 0;
  for (SecurityStatus s : {SecurityStatus::too_short, SecurityStatus::bad_header, SecurityStatus::unknown_address,
                           SecurityStatus::wrong_sender, SecurityStatus::wrong_session, SecurityStatus::unknown_key,
                           SecurityStatus::bad_mac, SecurityStatus::replayed, SecurityStatus::too_old,
                           SecurityStatus::truncated}) {
    n += count(s);
  }
  return n;
}

// ---------------------------------------------------------------- ReplayWindow

ReplayWindow::Verdict ReplayWindow::check(std::uint64_t seq) const noexcept {
  if (!any_ || seq > top_) return Verdict::fresh;
  if (top_ - seq >= kWindow) return Verdict::too_old;
  const std::uint64_t word = bits_[(seq / 64) % kWords];
  return (word >> (seq % 64)) & 1U ? Verdict::replayed : Verdict::fresh;
}

void ReplayWindow::accept(std::uint64_t seq) noexcept {
  if (!any_) {
    bits_.fill(0);
    top_ = seq;
    any_ = true;
  } else if (seq > top_) {
    // Clear every word the window slides into; words are only ever entered from below, so
    // the bits of a word above top_ are stale and must go before any is set.
    const std::uint64_t old_block = top_ / 64;
    const std::uint64_t new_block = seq / 64;
    if (new_block - old_block >= kWords) {
      bits_.fill(0);
    } else {
      for (std::uint64_t b = old_block + 1; b <= new_block; ++b) bits_[b % kWords] = 0;
    }
    top_ = seq;
  }
  bits_[(seq / 64) % kWords] |= std::uint64_t{1} << (seq % 64);
}

void ReplayWindow::reset() noexcept {
  bits_.fill(0);
  top_ = 0;
  any_ = false;
}

// ---------------------------------------------------------------- Authenticator

Authenticator::Authenticator(const SessionKey& key, const AuthenticatorConfig& config) : config_(config) {
  init_sodium();
  if (config.local_id == 0 || config.peer_id == 0) {
    throw InvalidArgument("authenticator: sender ids must be 1..255 (local_id " +
                                std::to_string(config.local_id) + ", peer_id " + std::to_string(config.peer_id) + ")");
  }
  if (config.local_id == config.peer_id) {
    throw InvalidArgument("authenticator: local_id and peer_id must differ (both " +
                                std::to_string(config.local_id) + "); each site needs its own sender id");
  }
  KeySlot& s = slots_[0];
  s.used = true;
  s.key_id = config.key_id;
  s.send_key = derive(key, config.session_id, config.local_id);
  s.recv_key = derive(key, config.session_id, config.peer_id);
  if (config.initial_sequence) {
    next_seq_ = *config.initial_sequence;
  } else {
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(
        std::chrono::system_clock::now().time_since_epoch());
    next_seq_ = static_cast<std::uint64_t>(us.count());
  }
}

Authenticator::~Authenticator() {
  for (KeySlot& s : slots_) {
    sodium_memzero(s.send_key.data(), s.send_key.size());
    sodium_memzero(s.recv_key.data(), s.recv_key.size());
  }
}

void Authenticator::accept_key(std::uint32_t key_id, const SessionKey& key) {
  if (find_slot(key_id) != nullptr) {
    throw InvalidArgument("authenticator: key id " + std::to_string(key_id) + " is already in use");
  }
  for (KeySlot& s : slots_) {
    if (!s.used) {
      s.used = true;
      s.key_id = key_id;
      s.recv_key = derive(key, config_.session_id, config_.peer_id);
      s.window.reset();
      return;
    }
  }
  throw InvalidArgument("authenticator: at most " + std::to_string(kMaxKeys) + " keys may be accepted at once");
}

Authenticator::KeySlot* Authenticator::find_slot(std::uint32_t key_id) noexcept {
  for (KeySlot& s : slots_) {
    if (s.used && s.key_id == key_id) return &s;
  }
  return nullptr;
}

void Authenticator::bump(SecurityStatus s) noexcept {
  drops_[static_cast<std::size_t>(s)].fetch_add(1, std::memory_order_relaxed);
}

void Authenticator::count_drop(SecurityStatus reason) noexcept {
  if (reason != SecurityStatus::ok) bump(reason);
}

SecurityStatus Authenticator::seal(std::span<const std::byte> payload, std::span<std::byte> out,
                                   std::size_t& written) noexcept {
  written = 0;
  SecurityStatus status = SecurityStatus::ok;
  if (payload.size() > kMaxPayloadBytes) {
    status = SecurityStatus::payload_too_large;
  } else if (out.size() < payload.size() + kOverheadBytes) {
    status = SecurityStatus::buffer_too_small;
  } else if (next_seq_ == UINT64_MAX) {
    status = SecurityStatus::sequence_exhausted;
  }
  if (status != SecurityStatus::ok) {
    bump(status);
    return status;
  }
  std::byte* p = out.data();
  p[0] = kMagic[0];
  p[1] = kMagic[1];
  p[2] = static_cast<std::byte>(kWireVersion);
  p[3] = static_cast<std::byte>(config_.local_id);
  put_be32(p + 4, config_.session_id);
  put_be32(p + 8, config_.key_id);
  put_be64(p + 12, next_seq_);
  // memmove: callers may seal a payload already sitting at out + kHeaderBytes.
  if (!payload.empty()) std::memmove(p + kHeaderBytes, payload.data(), payload.size());
  const std::size_t body = kHeaderBytes + payload.size();
  tag_of(p, body, slots_[0].send_key, uc(p + body));
  ++next_seq_;
  written = body + kTagBytes;
  sealed_.fetch_add(1, std::memory_order_relaxed);
  return SecurityStatus::ok;
}

SecurityStatus Authenticator::open(std::span<const std::byte> datagram, const core::Endpoint& from,
                                   std::span<const std::byte>& payload) noexcept {
  payload = {};
  const auto drop = [this](SecurityStatus s) noexcept {
    bump(s);
    return s;
  };
  if (config_.peer &&
      (from.address != config_.peer->address || (config_.peer->port != 0 && from.port != config_.peer->port))) {
    return drop(SecurityStatus::unknown_address);
  }
  if (datagram.size() < kOverheadBytes) return drop(SecurityStatus::too_short);
  const std::byte* p = datagram.data();
  if (p[0] != kMagic[0] || p[1] != kMagic[1] || std::to_integer<std::uint8_t>(p[2]) != kWireVersion) {
    return drop(SecurityStatus::bad_header);
  }
  if (std::to_integer<std::uint8_t>(p[3]) != config_.peer_id) return drop(SecurityStatus::wrong_sender);
  if (get_be32(p + 4) != config_.session_id) return drop(SecurityStatus::wrong_session);
  KeySlot* slot = find_slot(get_be32(p + 8));
  if (slot == nullptr) return drop(SecurityStatus::unknown_key);
  const std::uint64_t seq = get_be64(p + 12);
  // The window is consulted before the (costlier) MAC so a replay flood is cheap to drop,
  // but only updated after the MAC, so forged numbers cannot move it.
  switch (slot->window.check(seq)) {
    case ReplayWindow::Verdict::replayed: return drop(SecurityStatus::replayed);
    case ReplayWindow::Verdict::too_old: return drop(SecurityStatus::too_old);
    case ReplayWindow::Verdict::fresh: break;
  }
  const std::size_t body = datagram.size() - kTagBytes;
  std::array<unsigned char, kTagBytes> expected;
  tag_of(p, body, slot->recv_key, expected.data());
  if (crypto_verify_32(uc(p + body), expected.data()) != 0) {  // constant time
    return drop(SecurityStatus::bad_mac);
  }
  slot->window.accept(seq);
  accepted_.fetch_add(1, std::memory_order_relaxed);
  payload = datagram.subspan(kHeaderBytes, body - kHeaderBytes);
  return SecurityStatus::ok;
}

SecurityCounters Authenticator::counters() const noexcept {
  SecurityCounters c;
  c.sealed = sealed_.load(std::memory_order_relaxed);
  c.accepted = accepted_.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < kSecurityStatusCount; ++i) c.by_reason[i] = drops_[i].load(std::memory_order_relaxed);
  return c;
}

// ---------------------------------------------------------------- AuthenticatedTransport

std::error_code AuthenticatedTransport::send(std::span<const std::byte> payload) noexcept {
  std::size_t n = 0;
  switch (auth_.seal(payload, tx_buf_, n)) {
    case SecurityStatus::ok: break;
    case SecurityStatus::sequence_exhausted: return core::TransportErrc::closed;
    default: return core::TransportErrc::too_large;
  }
  return inner_.send(std::span<const std::byte>(tx_buf_.data(), n));
}

std::error_code AuthenticatedTransport::receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept {
  for (int drops = 0; drops < kMaxDropsPerReceive; ++drops) {
    core::DatagramInfo raw;
    if (const std::error_code ec = inner_.receive(rx_buf_, raw)) return ec;
    if (raw.truncated || raw.size > core::kMaxDatagramBytes) {
      auth_.count_drop(SecurityStatus::truncated);
      continue;
    }
    std::span<const std::byte> payload;
    if (auth_.open(std::span<const std::byte>(rx_buf_.data(), raw.size), raw.from, payload) != SecurityStatus::ok) {
      continue;
    }
    const std::size_t n = std::min(buffer.size(), payload.size());
    if (n > 0) std::memcpy(buffer.data(), payload.data(), n);
    info = raw;
    info.size = n;
    info.truncated = n < payload.size();
    return {};
  }
  return core::TransportErrc::would_block;
}

}  // namespace telementor::security
