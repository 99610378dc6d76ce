#include "boomdamp/server/roles.hpp"

#include <grp.h>

#include <algorithm>
#include <cerrno>
#include <vector>

namespace boomdamp::server {

std::optional<std::int64_t> system_group_lookup(const std::string& name) {
  // getgrnam_r: getgrnam's static result is not safe with the daemon's other threads.
  group g{};
  group* found = nullptr;
  std::vector<char> buf(4096);
  int err = 0;
  while ((err = ::getgrnam_r(name.c_str(), &g, buf.data(), buf.size(), &found)) == ERANGE &&
         buf.size() < (std::size_t{1} << 20)) {
    buf.resize(buf.size() * 2);  // a group with many members
  }
  if (err != 0 || found == nullptr) return std::nullopt;
  return static_cast<std::int64_t>(g.gr_gid);
}

RoleMap resolve_role_map(const daemon::IpcConfig& config, const GroupLookup& lookup,
                         std::vector<std::string>* warnings) {
  RoleMap m;
  m.technician_uids = config.technician_uids;
  m.operator_uids = config.operator_uids;
  auto resolve = [&](const std::vector<std::string>& names, std::vector<std::int64_t>& out,
                     const char* key) {
    for (const std::string& n : names) {
      if (const auto gid = lookup(n)) {
        out.push_back(*gid);
      } else if (warnings != nullptr) {
        warnings->push_back(std::string("ipc.") + key + ": group '" + n +
                            "' does not exist on this machine; ignored");
      }
    }
  };
  resolve(config.technician_groups, m.technician_gids, "technician_groups");
  resolve(config.operator_groups, m.operator_gids, "operator_groups");
  return m;
}

namespace {
bool contains(const std::vector<std::int64_t>& v, std::int64_t x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}
bool any_group_in(const PeerCredentials& p, const std::vector<std::int64_t>& gids) {
  if (p.gid >= 0 && contains(gids, p.gid)) return true;
  return std::any_of(p.groups.begin(), p.groups.end(),
                     [&](std::int64_t g) { return contains(gids, g); });
}
}  // namespace

ipc::Role map_role(const PeerCredentials& peer, const RoleMap& map) {
  if (peer.uid >= 0 && contains(map.technician_uids, peer.uid)) return ipc::Role::kTechnician;
  if (any_group_in(peer, map.technician_gids)) return ipc::Role::kTechnician;
  if (peer.uid >= 0 && contains(map.operator_uids, peer.uid)) return ipc::Role::kOperator;
  if (any_group_in(peer, map.operator_gids)) return ipc::Role::kOperator;
  return ipc::Role::kNone;
}

bool token_matches(std::string_view presented, std::string_view expected) noexcept {
  // Walk the expected token's length whatever was presented; fold the length difference in.
  unsigned diff = presented.size() == expected.size() ? 0U : 1U;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const unsigned char a = i < presented.size() ? static_cast<unsigned char>(presented[i]) : 0;
    diff |= a ^ static_cast<unsigned char>(expected[i]);
  }
  return diff == 0 && !expected.empty();
}

}  // namespace boomdamp::server
