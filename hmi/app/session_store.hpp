// Reads one session straight from the daemon's SQLite store (daemon/store's schema: sessions,
// events, telemetry, kpis), read-only, for `boomdamp-hmi report`, which runs without a daemon.
#pragma once

#include <cstdint>
#include <string>

#include "session_data.hpp"

namespace boomdamp::hmi {

bool ReadSessionFromDb(const std::string& db_path, std::int64_t session_id, SessionData* out,
                       std::string* error);

}  // namespace boomdamp::hmi
