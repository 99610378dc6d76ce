#include "boomdamp/store/records.hpp"

namespace boomdamp::store {

using nlohmann::json;
namespace safety = boomdamp::safety;

const char* event_kind_name(safety::EventKind k) noexcept {
  switch (k) {
    case safety::EventKind::kStateChanged:
      return "state_changed";
    case safety::EventKind::kFaultRaised:
      return "fault_raised";
    case safety::EventKind::kFaultCleared:
      return "fault_cleared";
    case safety::EventKind::kAcknowledged:
      return "acknowledged";
    case safety::EventKind::kRequestRefused:
      return "request_refused";
  }
  return "unknown";
}

EventRow event_row(std::uint64_t t_ns, const safety::Event& e) noexcept {
  EventRow r;
  r.t_ns = t_ns;
  copy_text(r.kind, event_kind_name(e.kind));
  switch (e.kind) {
    case safety::EventKind::kStateChanged:
      r.state_from = static_cast<std::int8_t>(e.from);
      r.state_to = static_cast<std::int8_t>(e.to);
      r.fault_code = safety::fault_code(e.fault);
      break;
    case safety::EventKind::kFaultRaised:
    case safety::EventKind::kFaultCleared:
      r.fault_code = safety::fault_code(e.fault);
      break;
    case safety::EventKind::kAcknowledged:
      break;
    case safety::EventKind::kRequestRefused:
      copy_text(r.request, safety::request_name(e.request));
      copy_text(r.reason, safety::refusal_name(e.reason));
      break;
  }
  return r;
}

json who_json(const Who& w) {
  auto id = [](std::int64_t v) { return v < 0 ? json(nullptr) : json(v); };
  return json{{"uid", id(w.uid)},
              {"gid", id(w.gid)},
              {"pid", id(w.pid)},
              {"role", ipc::role_name(w.role)},
              {"client", w.client}};
}

json event_json(const EventRow& e, std::uint64_t t0_ns) {
  const double t_s = e.t_ns >= t0_ns ? (e.t_ns - t0_ns) * 1e-9 : -((t0_ns - e.t_ns) * 1e-9);
  json j{{"t_s", t_s}, {"kind", e.kind}};
  if (e.state_from >= 0) j["from"] = safety::state_name(static_cast<safety::State>(e.state_from));
  if (e.state_to >= 0) j["to"] = safety::state_name(static_cast<safety::State>(e.state_to));
  if (e.fault_code != 0) {
    j["fault"] = safety::fault_name(static_cast<safety::Fault>(e.fault_code));
    j["code"] = e.fault_code;
  }
  if (e.request[0] != '\0') j["request"] = e.request;
  if (e.name[0] != '\0') {
    const std::string_view kind(e.kind);
    j[kind == "command" || kind == "command_refused" ? "cmd" : "name"] = e.name;
  }
  if (e.has_values) {
    j["old"] = std::isfinite(e.old_value) ? json(e.old_value) : json(nullptr);
    j["new"] = std::isfinite(e.new_value) ? json(e.new_value) : json(nullptr);
  }
  if (e.reason[0] != '\0') j["reason"] = e.reason;
  if (e.detail[0] != '\0') j["detail"] = e.detail;
  if (e.who.present) j["who"] = who_json(e.who);
  return j;
}

}  // namespace boomdamp::store
