// Role mapping from peer credentials, and the TCP token comparison.
#include "boomdamp/server/roles.hpp"

#include <gtest/gtest.h>

#include <map>

using boomdamp::ipc::Role;
using namespace boomdamp::server;

namespace {

const std::map<std::string, std::int64_t> kGroups{
    {"boomdamp", 990}, {"boomdamp-tech", 991}, {"users", 100}};

std::optional<std::int64_t> lookup(const std::string& n) {
  const auto it = kGroups.find(n);
  if (it == kGroups.end()) return std::nullopt;
  return it->second;
}

RoleMap default_map(std::vector<std::string>* warnings = nullptr) {
  boomdamp::daemon::IpcConfig
      c;  // operator_groups boomdamp, technician_groups boomdamp-tech, uid 0
  return resolve_role_map(c, lookup, warnings);
}

PeerCredentials peer(std::int64_t uid, std::int64_t gid, std::vector<std::int64_t> groups = {}) {
  return {uid, gid, 1234, std::move(groups)};
}

}  // namespace

TEST(Roles, RootIsATechnicianByDefault) {
  EXPECT_EQ(map_role(peer(0, 0), default_map()), Role::kTechnician);
}

TEST(Roles, PrimaryGroupGivesTheRole) {
  const RoleMap m = default_map();
  EXPECT_EQ(map_role(peer(1000, 990), m), Role::kOperator);
  EXPECT_EQ(map_role(peer(1000, 991), m), Role::kTechnician);
}

TEST(Roles, SupplementaryGroupsCount) {
  const RoleMap m = default_map();
  EXPECT_EQ(map_role(peer(1000, 1000, {100, 990}), m), Role::kOperator);
  EXPECT_EQ(map_role(peer(1000, 1000, {990, 991}), m), Role::kTechnician);  // technician wins
}

TEST(Roles, NoMatchingGroupIsNoRole) {
  const RoleMap m = default_map();
  EXPECT_EQ(map_role(peer(1000, 1000, {100}), m), Role::kNone);
  EXPECT_EQ(map_role(peer(-1, -1), m), Role::kNone);  // unknown credentials
}

TEST(Roles, UidListsAndEmptyDefaults) {
  boomdamp::daemon::IpcConfig c;
  c.operator_uids = {65534};
  c.technician_uids = {};  // root is then no technician by uid
  c.operator_groups = {};
  c.technician_groups = {"boomdamp-tech"};
  const RoleMap m = resolve_role_map(c, lookup, nullptr);
  EXPECT_EQ(map_role(peer(65534, 65534), m), Role::kOperator);
  EXPECT_EQ(map_role(peer(0, 0), m), Role::kNone);
  EXPECT_EQ(map_role(peer(65534, 65534, {991}), m), Role::kTechnician);
}

TEST(Roles, GroupsThatDoNotExistAreReported) {
  boomdamp::daemon::IpcConfig c;
  c.operator_groups = {"boomdamp", "no-such-group"};
  std::vector<std::string> warnings;
  const RoleMap m = resolve_role_map(c, lookup, &warnings);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("no-such-group"), std::string::npos);
  EXPECT_EQ(m.operator_gids, std::vector<std::int64_t>{990});
}

TEST(Roles, SystemLookupFindsRootsGroup) {
  EXPECT_EQ(system_group_lookup("root"), 0);
  EXPECT_FALSE(system_group_lookup("boomdamp-no-such-group-xyz"));
}

TEST(Token, ConstantTimeCompareIsExact) {
  EXPECT_TRUE(token_matches("0123456789abcdef", "0123456789abcdef"));
  EXPECT_FALSE(token_matches("0123456789abcdeF", "0123456789abcdef"));
  EXPECT_FALSE(token_matches("0123456789abcde", "0123456789abcdef"));
  EXPECT_FALSE(token_matches("0123456789abcdef0", "0123456789abcdef"));
  EXPECT_FALSE(token_matches("", "0123456789abcdef"));
  EXPECT_FALSE(token_matches("", ""));  // no token configured: nothing matches
}
