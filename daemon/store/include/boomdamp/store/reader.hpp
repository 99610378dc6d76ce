// Reading sessions back, for the IPC "sessions" / "session" commands: a read-only connection of
// its own (WAL lets it read while the writer writes) and cursors that hand out rows in chunks, so
// the IPC thread can stream a long session without holding up its other clients.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "boomdamp/store/store.hpp"

namespace boomdamp::store {

namespace sql {
class Db;
class Stmt;
}  // namespace sql

class SessionReader {
 public:
  // Opens `path` read-only. Throws StoreError (no such file, not a session store, newer schema).
  explicit SessionReader(const std::string& path, int busy_timeout_ms = 100);
  ~SessionReader();
  SessionReader(const SessionReader&) = delete;
  SessionReader& operator=(const SessionReader&) = delete;

  // Newest first: [{session}, ...] as in protocol.hpp.
  nlohmann::json sessions(int limit);
  std::optional<nlohmann::json> session(std::int64_t id);
  struct Counts {
    std::int64_t events = 0, telemetry = 0, kpis = 0;
  };
  Counts counts(std::int64_t id);
  // The detail of the newest event of this kind and name, over all sessions (the daemon's state
  // that outlives a restart: the valve adaptation's last estimate).
  std::optional<std::string> last_event_detail(std::string_view kind, std::string_view name);

  class Cursor {
   public:
    ~Cursor();
    // Rows ([[v, ...], ...]) until about max_bytes of JSON; an empty array once done.
    nlohmann::json next_rows(std::size_t max_bytes);
    bool done() const { return done_; }
    const nlohmann::json& columns() const { return columns_; }
    const std::string& table() const { return table_; }
    std::int64_t rows() const { return rows_; }

   private:
    friend class SessionReader;
    Cursor(std::string table, std::unique_ptr<sql::Stmt> stmt);
    std::string table_;
    std::unique_ptr<sql::Stmt> stmt_;
    nlohmann::json columns_;
    bool done_ = false;
    std::int64_t rows_ = 0;
  };
  // The reader must outlive its cursors.
  std::unique_ptr<Cursor> events(std::int64_t id);
  std::unique_ptr<Cursor> kpis(std::int64_t id);
  // Every stride-th telemetry row (stride >= 1).
  std::unique_ptr<Cursor> telemetry(std::int64_t id, std::int64_t stride);

 private:
  std::unique_ptr<sql::Db> db_;
};

}  // namespace boomdamp::store
