#include "boomdamp/safety/fault.hpp"

namespace boomdamp::safety {

const char* fault_name(Fault f) noexcept {
  if (f == Fault::kNone) return "none";
  const FaultInfo* info = fault_info(f);
  return info == nullptr ? "unknown" : info->name;
}

const char* fault_action(Fault f) noexcept {
  const FaultInfo* info = fault_info(f);
  return info == nullptr ? "" : info->action;
}

}  // namespace boomdamp::safety
