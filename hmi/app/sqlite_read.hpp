// What the HMI's read-only readers of the daemon's session store share (session_store.cpp,
// commissioning_data.cpp): owning handles for the SQLite C API and a column as text.
#pragma once

#include <sqlite3.h>

#include <memory>
#include <string>

namespace boomdamp::hmi {

struct DbCloser {
  void operator()(sqlite3* db) const { sqlite3_close(db); }
};
struct StmtFinalizer {
  void operator()(sqlite3_stmt* s) const { sqlite3_finalize(s); }
};
using DbHandle = std::unique_ptr<sqlite3, DbCloser>;
using StmtHandle = std::unique_ptr<sqlite3_stmt, StmtFinalizer>;

// The store opened read-only, waiting a little when the daemon is writing (WAL); nullptr and
// `error` set when it cannot be opened.
inline DbHandle OpenReadOnly(const std::string& path, std::string* error) {
  sqlite3* raw = nullptr;
  if (sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    *error = "cannot open " + path + ": " + (raw ? sqlite3_errmsg(raw) : "out of memory");
    sqlite3_close(raw);
    return nullptr;
  }
  DbHandle db(raw);
  sqlite3_busy_timeout(db.get(), 1000);
  return db;
}

// Column i of the current row as text ("" for NULL).
inline std::string ColumnText(sqlite3_stmt* s, int i) {
  const unsigned char* t = sqlite3_column_text(s, i);
  return t ? reinterpret_cast<const char*>(t) : "";
}

}  // namespace boomdamp::hmi
