#include "boomdamp/server/param_check.hpp"

namespace boomdamp::server {

std::string range_text(double lo, double hi, std::string_view unit) {
  std::string s = "[" + ipc::format_number(lo) + ", " + ipc::format_number(hi) + "]";
  if (!unit.empty()) s += " " + std::string(unit);
  return s;
}

ParamDecision check_param_changes(const control::ControllerParams& current, ipc::Role role,
                                  std::span<const ParamChange> changes) {
  ParamDecision d;
  const auto refuse = [&](std::string_view code, std::string text) {
    d.code = code;
    d.text = std::move(text);
    return d;
  };
  control::ControllerParams next = current;
  for (const ParamChange& ch : changes) {
    const control::ParamSpec& s = *ch.spec;
    const std::string name = std::string(s.section) + "." + std::string(s.key);
    if (s.access == control::Access::kTechnician && role != ipc::Role::kTechnician) {
      return refuse(ipc::code::kForbidden,
                    name + " is a technician parameter; your role is " + ipc::role_name(role));
    }
    if (!(ch.value >= s.min && ch.value <= s.max)) {
      return refuse(ipc::code::kRefused, name + " " + ipc::format_number(ch.value) + " outside " +
                                             range_text(s.min, s.max, s.unit));
    }
    // c and d: inside the limits as they are now (a change of the limits in the same request
    // does not widen them for it).
    if (s.field == &control::ControllerParams::c_N_per_m &&
        !(ch.value >= current.c_min_N_per_m && ch.value <= current.c_max_N_per_m)) {
      return refuse(ipc::code::kRefused,
                    "c_N_per_m " + ipc::format_number(ch.value) + " outside " +
                        range_text(current.c_min_N_per_m, current.c_max_N_per_m, "N/m"));
    }
    if (s.field == &control::ControllerParams::d_Ns_per_m &&
        !(ch.value >= current.d_min_Ns_per_m && ch.value <= current.d_max_Ns_per_m)) {
      return refuse(ipc::code::kRefused,
                    "d_Ns_per_m " + ipc::format_number(ch.value) + " outside " +
                        range_text(current.d_min_Ns_per_m, current.d_max_Ns_per_m, "N*s/m"));
    }
    next.*(s.field) = ch.value;
  }
  if (std::string err = control::validate(next); !err.empty()) {
    return refuse(ipc::code::kRefused, std::move(err));
  }
  d.ok = true;
  d.next = next;
  return d;
}

}  // namespace boomdamp::server
