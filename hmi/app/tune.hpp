// The tuning analysis' suggestion for c and d, from `boomdamp-sim tune --plant FILE --json` or
// from a JSON file of the same shape. The analysis takes seconds, so it runs on a thread of its
// own and the frame loop only polls for the result.
#pragma once

#include <atomic>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

namespace boomdamp::hmi {

struct TuneSuggestion {
  double c_N_per_m = std::numeric_limits<double>::quiet_NaN();
  double d_Ns_per_m = std::numeric_limits<double>::quiet_NaN();
  double slowest_decay_rate_1_s = std::numeric_limits<double>::quiet_NaN();
  double settle_time_estimate_s = std::numeric_limits<double>::quiet_NaN();
};

enum class TuneState { kNone, kRunning, kDone, kFailed };

struct TuneStatus {
  TuneState state = TuneState::kNone;
  TuneSuggestion suggestion;
  std::string source;  // the plant file or the JSON file
  std::string error;
};

// Parses the four keys above (all required, finite). False with *error naming what is wrong.
bool ParseTuneJson(const std::string& text, TuneSuggestion* out, std::string* error);
bool ReadTuneFile(const std::string& path, TuneSuggestion* out, std::string* error);

// Runs `sim_path tune --plant plant_path --json` on a thread. Destroying the job waits for it.
class TuneJob {
 public:
  TuneJob() = default;
  TuneJob(const TuneJob&) = delete;
  TuneJob& operator=(const TuneJob&) = delete;
  ~TuneJob();
  void Start(const std::string& sim_path, const std::string& plant_path);
  // The result once, when the run has finished; nullopt before and after.
  std::optional<TuneStatus> Poll();

 private:
  std::thread thread_;
  std::mutex mutex_;
  std::optional<TuneStatus> result_;
  std::atomic<bool> finished_{false};
};

}  // namespace boomdamp::hmi
