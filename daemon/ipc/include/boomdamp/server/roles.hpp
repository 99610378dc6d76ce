// Who may do what on the IPC socket: the peer's credentials (SO_PEERCRED uid/gid/pid plus the
// supplementary groups from SO_PEERGROUPS) mapped to a role by the daemon config's [ipc] lists.
// Pure: group names are resolved once at start through a lookup the caller passes in.
//
//   technician  uid in technician_uids (default [0]: root), or any group in technician_groups
//   operator    otherwise, uid in operator_uids or any group in operator_groups
//   none        otherwise: refused at the hello, and the refusal is audited
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "boomdamp/daemon/config.hpp"
#include "boomdamp/ipc/protocol.hpp"

namespace boomdamp::server {

struct PeerCredentials {
  std::int64_t uid = -1, gid = -1, pid = -1;
  std::vector<std::int64_t> groups;  // supplementary, the primary gid need not be repeated
};

struct RoleMap {
  std::vector<std::int64_t> technician_uids, operator_uids;
  std::vector<std::int64_t> technician_gids, operator_gids;
};

using GroupLookup = std::function<std::optional<std::int64_t>(const std::string& name)>;

// getgrnam(3).
std::optional<std::int64_t> system_group_lookup(const std::string& name);

// Group names that do not exist are skipped and reported in `warnings`.
RoleMap resolve_role_map(const daemon::IpcConfig& config, const GroupLookup& lookup,
                         std::vector<std::string>* warnings);

ipc::Role map_role(const PeerCredentials& peer, const RoleMap& map);

// Constant-time comparison of a presented token with the configured one (no early exit on the
// first differing byte, and none on a length mismatch either).
bool token_matches(std::string_view presented, std::string_view expected) noexcept;

}  // namespace boomdamp::server
