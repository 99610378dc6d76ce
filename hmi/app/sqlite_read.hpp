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

// Column i of the current row as text ("" for NULL).
inline std::string ColumnText(sqlite3_stmt* s, int i) {
  const unsigned char* t = sqlite3_column_text(s, i);
  return t ? reinterpret_cast<const char*>(t) : "";
}

}  // namespace boomdamp::hmi
