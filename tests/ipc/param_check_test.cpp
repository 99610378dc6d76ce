// The one check of a parameter change (issue 21, item 2): every parameter x role, and the bad
// values of c and d, table-tested like the supervisor's states x events.
#include "boomdamp/server/param_check.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "boomdamp/daemon/config.hpp"

using boomdamp::control::Access;
using boomdamp::control::ControllerParams;
using boomdamp::control::find_param;
using boomdamp::control::kParamSpecs;
using boomdamp::control::ParamSpec;
using boomdamp::ipc::Role;
using boomdamp::server::check_param_changes;
using boomdamp::server::ParamChange;
namespace code = boomdamp::ipc::code;
namespace param = boomdamp::ipc::param;

namespace {

// The daemon's own config: a valid set whose table entries are at their defaults.
ControllerParams defaults() {
  ControllerParams p =
      boomdamp::daemon::load_daemon_config(std::string(BOOMDAMP_ASSETS) + "/config/boomdampd.toml")
          .controller;
  for (const ParamSpec& s : kParamSpecs) p.*(s.field) = s.default_value;
  return p;
}

}  // namespace

TEST(ParamCheck, EveryParameterByRoleAtItsDefault) {
  const ControllerParams now = defaults();
  for (const ParamSpec& s : kParamSpecs) {
    for (Role role : {Role::kOperator, Role::kTechnician}) {
      const ParamChange ch{&s, s.default_value};
      const auto d = check_param_changes(now, role, {&ch, 1});
      const bool allowed = s.access == Access::kOperator || role == Role::kTechnician;
      EXPECT_EQ(d.ok, allowed) << s.key << " as " << boomdamp::ipc::role_name(role) << ": "
                               << d.text;
      if (!allowed) {
        EXPECT_EQ(d.code, code::kForbidden) << s.key;
        EXPECT_NE(d.text.find("is a technician parameter; your role is operator"),
                  std::string::npos);
      }
    }
  }
}

TEST(ParamCheck, BadValuesAreRefusedWithTheirRange) {
  const ControllerParams now = defaults();
  struct Case {
    const char* name;
    double value;
    Role role;
    const char* text;  // part of the refusal; nullptr: accepted
  };
  const Case cases[] = {
      {param::kC, 8e6, Role::kOperator, "c_N_per_m 8e6 outside [3e5, 6e6] N/m"},
      {param::kC, 2e8, Role::kTechnician, "spring_damper.c_N_per_m 2e8 outside [1e4, 1e8] N/m"},
      {param::kC, NAN, Role::kOperator, "outside [1e4, 1e8] N/m"},
      {param::kD, 8e5, Role::kOperator, "d_Ns_per_m 8e5 outside [9e5, 4e6] N*s/m"},
      {param::kD, 2e6, Role::kOperator, nullptr},
      {param::kCMax, 7e6, Role::kTechnician, nullptr},
      // A limit past the value it bounds: the whole set's validation says so.
      {param::kCMax, 5e5, Role::kTechnician, "spring_damper.c_N_per_m must be within the limits"},
      {param::kCMax, 7e6, Role::kOperator, "technician parameter"},
  };
  for (const Case& k : cases) {
    const ParamChange ch{find_param(k.name), k.value};
    ASSERT_NE(ch.spec, nullptr) << k.name;
    const auto d = check_param_changes(now, k.role, {&ch, 1});
    if (k.text == nullptr) {
      EXPECT_TRUE(d.ok) << k.name << " " << k.value << ": " << d.text;
      EXPECT_EQ(d.next.*(ch.spec->field), k.value);
    } else {
      EXPECT_FALSE(d.ok) << k.name << " " << k.value;
      EXPECT_NE(d.text.find(k.text), std::string::npos) << d.text;
      EXPECT_EQ(d.code, k.role == Role::kOperator && ch.spec->access == Access::kTechnician
                            ? code::kForbidden
                            : code::kRefused);
    }
  }
}

TEST(ParamCheck, ASetIsAppliedWholeOrNotAtAll) {
  const ControllerParams now = defaults();
  const std::vector<ParamChange> good_c_bad_d = {{find_param(param::kC), 1e6},
                                                 {find_param(param::kD), 5e6}};
  const auto d = check_param_changes(now, Role::kOperator, good_c_bad_d);
  EXPECT_FALSE(d.ok);
  EXPECT_NE(d.text.find("d_Ns_per_m 5e6 outside"), std::string::npos) << d.text;
  const std::vector<ParamChange> both = {{find_param(param::kC), 1e6},
                                         {find_param(param::kD), 2e6}};
  const auto ok = check_param_changes(now, Role::kOperator, both);
  ASSERT_TRUE(ok.ok) << ok.text;
  EXPECT_EQ(ok.next.c_N_per_m, 1e6);
  EXPECT_EQ(ok.next.d_Ns_per_m, 2e6);
}
