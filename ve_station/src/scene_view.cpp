#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/predictor/method.hpp>
#include <telementor/ve_station/scene_view.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace telementor::ve_station {

SceneView::SceneView(std::int64_t stale_after_ns) : stale_after_ns_(stale_after_ns) {}

void SceneView::on_pose(const proto::VePose& pose, std::int64_t receive_ns, bool local) {
  std::lock_guard lock(mutex_);
  auto& e = entries_[pose.station_id()];
  auto& v = e.view;
  if (v.received > 0 && pose.seq() > v.pose.seq() + 1) v.seq_gaps += pose.seq() - v.pose.seq() - 1;
  if (v.received == 0) e.first_receive_ns = receive_ns;
  v.station_id = pose.station_id();
  v.pose = pose;
  v.local = local;
  v.last_receive_ns = receive_ns;
  ++v.received;
  e.recent_receive_ns.push_back(receive_ns);
  while (!e.recent_receive_ns.empty() && e.recent_receive_ns.front() < receive_ns - 1'000'000'000)
    e.recent_receive_ns.pop_front();
  if (!local) {
    const core::Nanos latency{receive_ns - pose.source_time_ns()};
    e.recent_latency.emplace_back(receive_ns, latency);
    while (!e.recent_latency.empty() && e.recent_latency.front().first < receive_ns - 2'000'000'000)
      e.recent_latency.pop_front();
    e.all_latency.add(latency);
  }
}

void SceneView::on_session(const proto::VeSessionState& state) {
  std::lock_guard lock(mutex_);
  auto it = sessions_.find(state.station_id());
  // Reliable delivery keeps order per writer, but a restarted station starts at
  // revision 1 again: accept older revisions when they are newer in time.
  if (it == sessions_.end() || state.revision() >= it->second.revision() ||
      state.source_time_ns() > it->second.source_time_ns())
    sessions_[state.station_id()] = state;
}

void SceneView::on_hrtc_status(const proto::VeStatus& status, std::int64_t receive_ns) {
  std::lock_guard lock(mutex_);
  hrtc_ = status;
  hrtc_receive_ns_ = receive_ns;
}

SceneSnapshot SceneView::snapshot(std::int64_t now_ns) const {
  std::lock_guard lock(mutex_);
  SceneSnapshot s;
  if (hrtc_ && now_ns - hrtc_receive_ns_ <= stale_after_ns_) s.hrtc = hrtc_;
  for (const auto& [id, e] : entries_) {
    if (now_ns - e.view.last_receive_ns > stale_after_ns_) continue;
    ParticipantView v = e.view;
    std::size_t in_window = 0;
    for (auto t : e.recent_receive_ns)
      if (t >= now_ns - 1'000'000'000) ++in_window;
    v.rate_hz = static_cast<double>(in_window);
    core::DurationHistogram recent;
    for (const auto& [t, latency] : e.recent_latency) recent.add(latency);
    v.latency_recent = recent.summary();
    s.participants.push_back(std::move(v));
  }
  auto order = [](const ParticipantView& p) {
    switch (p.pose.role()) {
      case proto::VE_ROLE_MENTOR: return 0;
      case proto::VE_ROLE_TRAINEE: return 1;
      default: return 2;
    }
  };
  std::stable_sort(s.participants.begin(), s.participants.end(),
                   [&](const auto& a, const auto& b) { return order(a) < order(b); });
  const ParticipantView* m = nullptr;
  const ParticipantView* t = nullptr;
  for (const auto& p : s.participants) {
    if (p.pose.role() == proto::VE_ROLE_MENTOR && !m) m = &p;
    if (p.pose.role() == proto::VE_ROLE_TRAINEE && !t) t = &p;
  }
  if (m && t) {
    const auto& a = m->pose.tool().position_mm();
    const auto& b = t->pose.tool().position_mm();
    s.tracking_error_mm = std::sqrt((a.x() - b.x()) * (a.x() - b.x()) + (a.y() - b.y()) * (a.y() - b.y()) +
                                    (a.z() - b.z()) * (a.z() - b.z()));
  }
  s.session.entries = sessions_;
  for (const auto& [id, st] : sessions_) {
    if (st.leaving()) continue;
    // Capture by init-capture: clang before 16 cannot capture structured bindings.
    auto newer = [&st = st](const std::optional<proto::VeSessionState>& cur) {
      return !cur || st.source_time_ns() > cur->source_time_ns();
    };
    if (st.role() == proto::VE_ROLE_MENTOR && newer(s.session.mentor)) s.session.mentor = st;
    if (st.role() == proto::VE_ROLE_TRAINEE && newer(s.session.trainee)) s.session.trainee = st;
  }
  return s;
}

std::map<std::uint64_t, std::pair<proto::VeRole, core::DurationSummary>> SceneView::latency_report() const {
  std::lock_guard lock(mutex_);
  std::map<std::uint64_t, std::pair<proto::VeRole, core::DurationSummary>> out;
  for (const auto& [id, e] : entries_)
    if (!e.view.local) out[id] = {e.view.pose.role(), e.all_latency.summary()};
  return out;
}

std::map<proto::VeRole, core::DurationSummary> SceneView::latency_by_role() const {
  std::map<proto::VeRole, core::DurationHistogram> pooled;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, e] : entries_) {
      if (e.view.local) continue;
      pooled[e.view.pose.role()].merge(e.all_latency);
      pooled[proto::VE_ROLE_UNSPECIFIED].merge(e.all_latency);
    }
  }
  std::map<proto::VeRole, core::DurationSummary> out;
  for (const auto& [role, histogram] : pooled) out[role] = histogram.summary();
  return out;
}

std::map<std::uint64_t, double> SceneView::mean_rates_hz() const {
  std::lock_guard lock(mutex_);
  std::map<std::uint64_t, double> out;
  for (const auto& [id, e] : entries_) {
    if (e.view.local || e.view.received < 2) continue;
    const double span_s = static_cast<double>(e.view.last_receive_ns - e.first_receive_ns) * 1e-9;
    out[id] = span_s > 0 ? static_cast<double>(e.view.received - 1) / span_s : 0.0;
  }
  return out;
}

namespace {

std::string role_name(proto::VeRole r) { return std::string(core::to_string(ve_link::from_proto(r))); }
std::string predictor_name(proto::VePredictor p) {
  const auto v = ve_link::from_proto(p);
  return v ? std::string(predictor::to_string(*v)) : "?";
}
std::string link_name(proto::VeLinkStatus s) { return std::string(core::to_string(ve_link::from_proto(s))); }
template <typename... Args>
std::string format(const char* fmt, Args... args) {
  char b[512];
  std::snprintf(b, sizeof b, fmt, args...);
  return b;
}
std::vector<std::string> hrtc_fields(const proto::VeStatus& h) {
  const auto& r = h.predicted_remote().position_mm();
  const auto& f = h.guiding_force_n();
  return {format("HRTC: predicted remote (%.2f, %.2f, %.2f) mm", r.x(), r.y(), r.z()),
          format("guiding force (%.2f, %.2f, %.2f) N", f.x(), f.y(), f.z()),
          format("mentoring %s", h.mentoring() ? "on" : "off"),
          format("kp %.3g N/mm kd %.3g N*s/mm", h.kp_n_mm(), h.kd_n_s_mm()),
          format("T_d^max %.1f ms", h.link().td_max_ms()),
          format("late %llu", static_cast<unsigned long long>(h.link().packets_late())),
          format("status drops %llu", static_cast<unsigned long long>(h.status_dropped()))};
}
std::string join(const std::vector<std::string>& fields, const char* separator) {
  std::string out;
  for (const auto& f : fields) {
    if (!out.empty()) out += separator;
    out += f;
  }
  return out;
}
// Appends the fields joined by " | ", starting a new line (indented) wherever the next
// field would pass `width` columns (a field longer than a whole line is cut by cut_lines).
void append_wrapped(std::string& out, const std::vector<std::string>& fields, std::size_t width, std::size_t indent) {
  std::string line;
  bool first_line = true;
  for (const auto& f : fields) {
    if (!line.empty() && line.size() + 3 + f.size() > width) {
      out += line + "\n";
      line.clear();
      first_line = false;
    }
    if (line.empty())
      line = first_line ? f : std::string(indent, ' ') + f;
    else
      line += " | " + f;
  }
  if (!line.empty()) out += line + "\n";
}
// Cuts every line to `width` printed columns; escape sequences (the colours) take no
// column and are kept, and a cut line ends with a reset so no colour leaks.
std::string cut_lines(const std::string& text, std::size_t width) {
  std::string out;
  std::size_t column = 0;
  bool cut = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\x1b') {
      const std::size_t end = text.find_first_of("ABCDEFGHJKSTfmsu", i);
      const std::size_t stop = end == std::string::npos ? text.size() : end + 1;
      out.append(text, i, stop - i);
      i = stop - 1;
      continue;
    }
    if (c == '\n') {
      if (cut) out += "\x1b[0m";
      out += c;
      column = 0;
      cut = false;
      continue;
    }
    if (column < width) {
      out += c;
      ++column;
    } else {
      cut = true;
    }
  }
  return out;
}

// One entry per site: its station and its own predictor (each HRTC chooses its own).
std::vector<std::string> session_fields(const SessionView& session) {
  auto site = [](const char* role, const std::optional<proto::VeSessionState>& e) {
    if (!e) return std::string(role) + " -";
    return std::string(role) + " " + e->station_name() + " (predictor " + predictor_name(e->predictor()) + ")";
  };
  const auto& lead = session.mentor ? session.mentor : session.trainee;
  return {"session: " + site("mentor", session.mentor), site("trainee", session.trainee),
          std::string("mentoring ") + (lead ? (lead->mentoring() ? "on" : "off") : "?")};
}

// The one-line-per-participant table needs this many columns; narrower terminals get two
// lines per participant.
constexpr std::size_t kWideTableColumns = 155;

}  // namespace

std::string render(const SceneSnapshot& s, const std::string& title, bool ansi, int width_columns) {
  std::string out;
  if (!ansi) {
    out += title + " | " + join(session_fields(s.session), " ");
    if (s.tracking_error_mm) out += format(" | error %.2f mm", *s.tracking_error_mm);
    out += "\n";
    if (s.hrtc) out += "  " + join(hrtc_fields(*s.hrtc), " | ") + "\n";
    for (const auto& p : s.participants) {
      const auto& q = p.pose;
      const auto& pos = q.tool().position_mm();
      out += format("  %s %s%s pos=(%.2f, %.2f, %.2f) mm rate=%.0f Hz dds_p99=%.3f ms link=%s delay=%.2f ms "
                    "jitter=%.2f ms lost=%llu predictor=%s servo=%.1f/%.1f us overruns=%llu\n",
                    role_name(q.role()).c_str(), q.station_name().c_str(), p.local ? "*" : "", pos.x(), pos.y(), pos.z(),
                    p.rate_hz, core::to_ms(p.latency_recent.p99), link_name(q.link_status()).c_str(),
                    q.link().delay_ms(), q.link().jitter_ms(),
                    static_cast<unsigned long long>(q.link().packets_lost()), predictor_name(q.predictor()).c_str(),
                    q.servo().tick_mean_us(), q.servo().tick_max_us(),
                    static_cast<unsigned long long>(q.servo().overruns()));
    }
    return out;
  }
  const std::size_t width = static_cast<std::size_t>(std::clamp(width_columns, 40, 1000));
  const bool wide = width >= kWideTableColumns;
  std::string body;
  body += title.substr(0, width) + "\n";
  append_wrapped(body, session_fields(s.session), width, 2);
  body += "\n";
  // The link column is coloured; the escape codes go in after the widths are laid out.
  const auto coloured = [](const proto::VePose& q) {
    return std::string(q.link_status() == proto::VE_LINK_UP ? "\x1b[32m" : "\x1b[33m");
  };
  if (wide) {
    body += format("%-8s %-14s %9s %9s %9s %7s %8s %8s %-11s %8s %8s %7s %-12s %14s %9s\n", "role", "name", "x_mm",
                   "y_mm", "z_mm", "Hz", "dds_p50", "dds_p99", "link", "delay_ms", "jitter", "lost", "predictor",
                   "servo_us m/max", "overruns");
  } else {
    body += format("%-7s %-12s %8s %8s %8s %5s %-11s %-12s\n", "role", "name", "x_mm", "y_mm", "z_mm", "Hz", "link",
                   "predictor");
  }
  for (const auto& p : s.participants) {
    const auto& q = p.pose;
    const auto& pos = q.tool().position_mm();
    const std::string name = q.station_name() + (p.local ? "*" : "");
    const std::string p50 = p.local ? "-" : format("%.3f", core::to_ms(p.latency_recent.p50));
    const std::string p99 = p.local ? "-" : format("%.3f", core::to_ms(p.latency_recent.p99));
    const std::string link = coloured(q) + format("%-11s", link_name(q.link_status()).c_str()) + "\x1b[0m";
    if (wide) {
      body += format("%-8s %-14.14s %9.2f %9.2f %9.2f %7.1f %8s %8s ", role_name(q.role()).c_str(), name.c_str(),
                     pos.x(), pos.y(), pos.z(), p.rate_hz, p50.c_str(), p99.c_str()) +
              link +
              format(" %8.2f %8.2f %7llu %-12s %6.1f/%-7.1f %9llu\n", q.link().delay_ms(), q.link().jitter_ms(),
                     static_cast<unsigned long long>(q.link().packets_lost()), predictor_name(q.predictor()).c_str(),
                     q.servo().tick_mean_us(), q.servo().tick_max_us(),
                     static_cast<unsigned long long>(q.servo().overruns()));
      continue;
    }
    body += format("%-7.7s %-12.12s %8.2f %8.2f %8.2f %5.0f ", role_name(q.role()).c_str(), name.c_str(), pos.x(),
                   pos.y(), pos.z(), p.rate_hz) +
            link + format(" %-12.12s\n", predictor_name(q.predictor()).c_str());
    append_wrapped(body,
                   {format("  dds p50/p99 %s/%s ms", p50.c_str(), p99.c_str()),
                    format("delay %.2f ms jitter %.2f ms lost %llu", q.link().delay_ms(), q.link().jitter_ms(),
                           static_cast<unsigned long long>(q.link().packets_lost())),
                    format("servo %.1f/%.1f us overruns %llu", q.servo().tick_mean_us(), q.servo().tick_max_us(),
                           static_cast<unsigned long long>(q.servo().overruns()))},
                   width, 2);
  }
  if (s.participants.empty()) body += "(no participant seen yet)\n";
  body += "\n";
  if (s.tracking_error_mm) body += format("tracking error |mentor - trainee|: %.2f mm\n", *s.tracking_error_mm);
  if (s.hrtc) append_wrapped(body, hrtc_fields(*s.hrtc), width, 2);
  body += "(* = this station's tool, from its HRTC)\n";
  // The two-line layout's table row is 78 columns: a narrower terminal sees it cut (the
  // wrapped lines under it keep every figure).
  body = cut_lines(body, width);
  out += "\x1b[H\x1b[2J";  // home + clear
  out += "\x1b[1m";
  out += body.substr(0, body.find('\n'));
  out += "\x1b[0m";
  out += body.substr(body.find('\n'));
  return out;
}

}  // namespace telementor::ve_station
