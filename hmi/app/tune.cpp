#include "tune.hpp"

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace boomdamp::hmi {

bool ParseTuneJson(const std::string& text, TuneSuggestion* out, std::string* error) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    *error = std::string("tuning JSON does not parse: ") + e.what();
    return false;
  }
  const std::pair<const char*, double*> keys[] = {
      {"c_N_per_m", &out->c_N_per_m},
      {"d_Ns_per_m", &out->d_Ns_per_m},
      {"slowest_decay_rate_1_s", &out->slowest_decay_rate_1_s},
      {"settle_time_estimate_s", &out->settle_time_estimate_s},
  };
  for (const auto& [key, field] : keys) {
    const auto it = j.find(key);
    if (it == j.end() || !it->is_number() || !std::isfinite(it->get<double>())) {
      *error = std::string("tuning JSON has no finite number \"") + key + "\"";
      return false;
    }
    *field = it->get<double>();
  }
  return true;
}

bool ReadTuneFile(const std::string& path, TuneSuggestion* out, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    *error = "cannot read " + path;
    return false;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseTuneJson(ss.str(), out, error);
}

namespace {

// Single quotes around an argument for /bin/sh.
std::string ShellQuote(const std::string& s) {
  std::string q = "'";
  for (char ch : s) {
    if (ch == '\'') {
      q += "'\\''";
    } else {
      q += ch;
    }
  }
  return q + "'";
}

}  // namespace

TuneJob::~TuneJob() {
  if (thread_.joinable()) thread_.join();
}

void TuneJob::Start(const std::string& sim_path, const std::string& plant_path) {
  if (thread_.joinable()) thread_.join();
  finished_ = false;
  thread_ = std::thread([this, sim_path, plant_path] {
    TuneStatus st;
    st.source = plant_path;
    const std::string cmd =
        ShellQuote(sim_path) + " tune --plant " + ShellQuote(plant_path) + " --json 2>&1";
    std::string output;
    FILE* pipe = popen(cmd.c_str(), "r");
    if (pipe == nullptr) {
      st.state = TuneState::kFailed;
      st.error = "cannot run " + sim_path;
    } else {
      char buf[4096];
      std::size_t n;
      while ((n = std::fread(buf, 1, sizeof buf, pipe)) > 0) output.append(buf, n);
      const int status = pclose(pipe);
      if (status != 0) {
        st.state = TuneState::kFailed;
        st.error = sim_path + " tune exited with status " +
                   std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : status) + ": " +
                   output.substr(0, 200);
      } else if (!ParseTuneJson(output, &st.suggestion, &st.error)) {
        st.state = TuneState::kFailed;
      } else {
        st.state = TuneState::kDone;
      }
    }
    std::lock_guard lock(mutex_);
    result_ = std::move(st);
    finished_ = true;
  });
}

std::optional<TuneStatus> TuneJob::Poll() {
  if (!finished_) return std::nullopt;
  std::lock_guard lock(mutex_);
  std::optional<TuneStatus> r = std::move(result_);
  result_.reset();
  return r;
}

}  // namespace boomdamp::hmi
