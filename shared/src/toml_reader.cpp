#include "boomdamp/toml_reader.hpp"

#include <cmath>
#include <sstream>

namespace boomdamp {

TableReader::TableReader(const toml::table& table, std::string file, std::string prefix)
    : table_(&table), file_(std::move(file)), prefix_(std::move(prefix)) {}

toml::table TableReader::parse_file(const std::string& path) {
  try {
    return toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    std::ostringstream msg;
    if (e.source().begin.line == 0) throw ConfigError(path + ": cannot open the file for reading");
    msg << path << ":" << e.source().begin.line << ":" << e.source().begin.column << ": "
        << e.description();
    throw ConfigError(msg.str());
  }
}

toml::table TableReader::parse_text(std::string_view text, const std::string& name) {
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    std::ostringstream msg;
    msg << name << ":" << e.source().begin.line << ":" << e.source().begin.column << ": "
        << e.description();
    throw ConfigError(msg.str());
  }
}

std::string TableReader::path_of(std::string_view key) const {
  return prefix_.empty() ? std::string(key) : prefix_ + "." + std::string(key);
}

void TableReader::fail(std::string_view key, std::string_view what) const {
  throw ConfigError(file_ + ": key '" + path_of(key) + "': " + std::string(what));
}

bool TableReader::has(std::string_view key) const { return table_->contains(key); }

const toml::node* TableReader::find(std::string_view key) {
  const toml::node* node = table_->get(key);
  if (node != nullptr) used_.emplace(key);
  return node;
}

double TableReader::as_double(std::string_view key, const toml::node& node) const {
  if (auto v = node.value_exact<double>()) return *v;
  if (auto i = node.value_exact<int64_t>()) return static_cast<double>(*i);
  fail(key, "must be a number");
}

void TableReader::check_range(std::string_view key, double value, double min, double max) const {
  if (!std::isfinite(value) || value < min || value > max) {
    std::ostringstream msg;
    msg << "must be in [" << min << ", " << max << "], got " << value;
    fail(key, msg.str());
  }
}

double TableReader::require_double(std::string_view key) {
  const toml::node* node = find(key);
  if (node == nullptr) fail(key, "missing required key");
  double v = as_double(key, *node);
  if (!std::isfinite(v)) fail(key, "must be finite");
  return v;
}

double TableReader::require_double(std::string_view key, double min, double max) {
  double v = require_double(key);
  check_range(key, v, min, max);
  return v;
}

double TableReader::get_double(std::string_view key, double fallback) {
  const toml::node* node = find(key);
  if (node == nullptr) return fallback;
  double v = as_double(key, *node);
  if (!std::isfinite(v)) fail(key, "must be finite");
  return v;
}

double TableReader::get_double(std::string_view key, double fallback, double min, double max) {
  double v = get_double(key, fallback);
  check_range(key, v, min, max);
  return v;
}

int64_t TableReader::require_int(std::string_view key, int64_t min, int64_t max) {
  const toml::node* node = find(key);
  if (node == nullptr) fail(key, "missing required key");
  auto v = node->value_exact<int64_t>();
  if (!v) fail(key, "must be an integer");
  check_range(key, static_cast<double>(*v), static_cast<double>(min), static_cast<double>(max));
  return *v;
}

int64_t TableReader::get_int(std::string_view key, int64_t fallback, int64_t min, int64_t max) {
  if (!has(key)) return fallback;
  return require_int(key, min, max);
}

bool TableReader::get_bool(std::string_view key, bool fallback) {
  const toml::node* node = find(key);
  if (node == nullptr) return fallback;
  auto v = node->value_exact<bool>();
  if (!v) fail(key, "must be true or false");
  return *v;
}

std::string TableReader::require_string(std::string_view key) {
  const toml::node* node = find(key);
  if (node == nullptr) fail(key, "missing required key");
  auto v = node->value_exact<std::string>();
  if (!v) fail(key, "must be a string");
  // TOML allows "\u0000"; every use of these strings (paths, group names, URLs) would see only
  // the part before it.
  if (v->find('\0') != std::string::npos) fail(key, "must not contain a NUL character");
  return *v;
}

std::string TableReader::get_string(std::string_view key, std::string fallback) {
  if (!has(key)) return fallback;
  return require_string(key);
}

std::vector<double> TableReader::get_double_array(std::string_view key) {
  std::vector<double> out;
  const toml::node* node = find(key);
  if (node == nullptr) return out;
  const toml::array* arr = node->as_array();
  if (arr == nullptr) fail(key, "must be an array of numbers");
  for (const toml::node& el : *arr) {
    // TOML has nan and inf: as for a single number, they are refused here (a NaN would even pass
    // an "increasing" check, every comparison with it being false).
    const double v = as_double(key, el);
    if (!std::isfinite(v)) fail(key, "must be an array of finite numbers");
    out.push_back(v);
  }
  return out;
}

std::vector<std::string> TableReader::get_string_array(std::string_view key,
                                                       std::vector<std::string> fallback) {
  const toml::node* node = find(key);
  if (node == nullptr) return fallback;
  const toml::array* arr = node->as_array();
  if (arr == nullptr) fail(key, "must be an array of strings");
  std::vector<std::string> out;
  for (const toml::node& el : *arr) {
    auto v = el.value_exact<std::string>();
    if (!v) fail(key, "must be an array of strings");
    if (v->find('\0') != std::string::npos) fail(key, "must not contain a NUL character");
    out.push_back(*v);
  }
  return out;
}

std::vector<int64_t> TableReader::get_int_array(std::string_view key, std::vector<int64_t> fallback,
                                                int64_t min, int64_t max) {
  const toml::node* node = find(key);
  if (node == nullptr) return fallback;
  const toml::array* arr = node->as_array();
  if (arr == nullptr) fail(key, "must be an array of integers");
  std::vector<int64_t> out;
  for (const toml::node& el : *arr) {
    auto v = el.value_exact<int64_t>();
    if (!v) fail(key, "must be an array of integers");
    check_range(key, static_cast<double>(*v), static_cast<double>(min), static_cast<double>(max));
    out.push_back(*v);
  }
  return out;
}

TableReader TableReader::require_table(std::string_view key) {
  auto t = get_table(key);
  if (!t) fail(key, "missing required table");
  return *t;
}

std::optional<TableReader> TableReader::get_table(std::string_view key) {
  const toml::node* node = find(key);
  if (node == nullptr) return std::nullopt;
  const toml::table* t = node->as_table();
  if (t == nullptr) fail(key, "must be a table");
  return TableReader(*t, file_, path_of(key));
}

std::vector<TableReader> TableReader::get_table_array(std::string_view key) {
  std::vector<TableReader> out;
  const toml::node* node = find(key);
  if (node == nullptr) return out;
  const toml::array* arr = node->as_array();
  if (arr == nullptr || !arr->is_array_of_tables()) fail(key, "must be an array of tables");
  size_t i = 0;
  for (const toml::node& el : *arr) {
    out.emplace_back(*el.as_table(), file_, path_of(key) + "[" + std::to_string(i++) + "]");
  }
  return out;
}

std::vector<TableReader> TableReader::require_table_array(std::string_view key) {
  if (!has(key)) fail(key, "missing required array of tables");
  return get_table_array(key);
}

void TableReader::finish() const {
  for (const auto& [key, node] : *table_) {
    if (used_.find(key.str()) == used_.end()) fail(key.str(), "unknown key");
  }
}

}  // namespace boomdamp
