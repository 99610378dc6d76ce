// One check of a parameter change, for both commands that change parameters: `set` (c and/or d,
// the operator's) and `set_param` (any entry of control::kParamSpecs). Pure: the current set, the
// caller's role and the changes in, a decision out - applied as a whole or not at all.
// In this order, the first failure deciding:
//   1. the role may set the parameter (a technician parameter needs a technician): forbidden;
//   2. the value is inside the table's range: refused, "NAME V outside [MIN, MAX] UNIT";
//   3. c and d are inside the current limits (the operator's range): refused,
//      "c_N_per_m V outside [c_min, c_max] N/m";
//   4. the whole new set passes control::validate() (a limit past the value it bounds, ...).
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "boomdamp/control/params.hpp"
#include "boomdamp/ipc/protocol.hpp"

namespace boomdamp::server {

struct ParamChange {
  const control::ParamSpec* spec;  // from control::find_param()
  double value;
};

struct ParamDecision {
  bool ok = false;
  std::string_view code;           // ipc::code::kForbidden or kRefused when !ok
  std::string text;                // the refusal's words when !ok
  control::ControllerParams next;  // the set with the changes, when ok
};

ParamDecision check_param_changes(const control::ControllerParams& current, ipc::Role role,
                                  std::span<const ParamChange> changes);

// "[3e5, 6e6] N/m": a range as refusals say it.
std::string range_text(double lo, double hi, std::string_view unit);

}  // namespace boomdamp::server
