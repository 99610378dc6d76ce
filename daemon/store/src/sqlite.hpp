// A thin RAII layer over the SQLite C API for the store's writer and readers: errors become
// StoreError with SQLite's own message.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>

#include "boomdamp/store/store.hpp"

namespace boomdamp::store::sql {

class Db;

class Stmt {
 public:
  Stmt() = default;
  Stmt(sqlite3* db, std::string_view sql);
  Stmt(Stmt&& o) noexcept : db_(o.db_), s_(std::exchange(o.s_, nullptr)) {}
  Stmt& operator=(Stmt&& o) noexcept {
    if (this != &o) {
      finalize();
      db_ = o.db_;
      s_ = std::exchange(o.s_, nullptr);
    }
    return *this;
  }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  ~Stmt() { finalize(); }

  Stmt& bind(int i, double v);
  Stmt& bind(int i, std::int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Stmt& bind_text(int i, std::string_view v);
  Stmt& bind_null(int i);
  // A zero-length blob binds as an empty BLOB, not NULL.
  Stmt& bind_blob(int i, std::span<const std::uint8_t> v);
  // Binds NULL for a non-finite double (SQLite has no NaN: it would store NULL anyway).
  Stmt& bind_real_or_null(int i, double v);
  Stmt& bind_text_or_null(int i, std::string_view v);
  // True: a row is ready. False: done. Throws on error.
  bool step();
  // step() until done, then reset.
  void run();
  void reset();

  int columns() const { return sqlite3_column_count(s_); }
  int type(int i) const { return sqlite3_column_type(s_, i); }
  std::int64_t int64(int i) const { return sqlite3_column_int64(s_, i); }
  double real(int i) const { return sqlite3_column_double(s_, i); }
  std::string text(int i) const;
  const char* name(int i) const { return sqlite3_column_name(s_, i); }
  bool valid() const { return s_ != nullptr; }

 private:
  void finalize() {
    if (s_ != nullptr) sqlite3_finalize(s_);
    s_ = nullptr;
  }
  sqlite3* db_ = nullptr;
  sqlite3_stmt* s_ = nullptr;
};

class Db {
 public:
  Db() = default;
  // flags: SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, or SQLITE_OPEN_READONLY.
  Db(const std::string& path, int flags, int busy_timeout_ms);
  Db(Db&& o) noexcept : db_(std::exchange(o.db_, nullptr)) {}
  Db& operator=(Db&& o) noexcept {
    if (this != &o) {
      close();
      db_ = std::exchange(o.db_, nullptr);
    }
    return *this;
  }
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;
  ~Db() { close(); }

  void exec(std::string_view sql);
  Stmt prepare(std::string_view sql) { return Stmt(db_, sql); }
  std::int64_t scalar_int(std::string_view sql);
  std::string scalar_text(std::string_view sql);
  std::int64_t last_insert_rowid() const { return sqlite3_last_insert_rowid(db_); }
  std::string errmsg() const { return db_ ? sqlite3_errmsg(db_) : "database not open"; }
  sqlite3* get() const { return db_; }
  bool is_open() const { return db_ != nullptr; }
  void close();

 private:
  sqlite3* db_ = nullptr;
};

// Creates the tables or brings an older file up to kSchemaVersion. Throws StoreError, e.g. for a
// file written by a newer daemon.
void migrate(Db& db);
// PRAGMA journal_mode=WAL, synchronous=NORMAL, foreign_keys=ON.
void configure_writer(Db& db);

}  // namespace boomdamp::store::sql
