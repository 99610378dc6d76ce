#include "script.hpp"

#include <cctype>
#include <fstream>
#include <map>
#include <sstream>

namespace boomdamp::hmi {

bool ParseScript(const std::string& text, const std::string& name, std::vector<ScriptStep>* out,
                 std::string* error) {
  using K = ScriptStep::Kind;
  // keyword -> kind, number of word arguments, whether a trailing number follows
  struct Syntax {
    K kind;
    int words;
    bool number;
  };
  static const std::map<std::string, Syntax> kSyntax = {
      {"wait_live", {K::kWaitLive, 0, true}},
      {"wait_not_live", {K::kWaitNotLive, 0, true}},
      {"wait_state", {K::kWaitState, 1, true}},
      {"wait_file", {K::kWaitFile, 1, true}},
      {"sleep", {K::kSleep, 0, true}},
      {"click", {K::kClick, 1, false}},
      {"press", {K::kPress, 1, false}},
      {"release", {K::kRelease, 0, false}},
      {"snapshot", {K::kSnapshot, 1, false}},
      {"expect_text", {K::kExpectText, 2, false}},
      {"expect_live", {K::kExpectLive, 0, false}},
      {"expect_not_live", {K::kExpectNotLive, 0, false}},
      {"quit", {K::kQuit, 0, false}},
  };
  std::istringstream in(text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream words(line);
    std::string keyword;
    if (!(words >> keyword)) continue;
    const auto it = kSyntax.find(keyword);
    auto fail = [&](const std::string& what) {
      *error = name + ":" + std::to_string(n) + ": " + what;
      return false;
    };
    if (it == kSyntax.end()) return fail("unknown step '" + keyword + "'");
    ScriptStep step{it->second.kind, "", "", 0, n};
    if (it->second.words >= 1 && !(words >> step.arg)) return fail(keyword + " needs an argument");
    if (it->second.words >= 2) {
      // The expected text is the rest of the line (it may contain spaces).
      std::getline(words >> std::ws, step.arg2);
      while (!step.arg2.empty() && std::isspace(static_cast<unsigned char>(step.arg2.back()))) {
        step.arg2.pop_back();
      }
      if (step.arg2.empty()) return fail(keyword + " needs a value");
    }
    if (it->second.number && !(words >> step.seconds)) {
      return fail(keyword + " needs a time in seconds");
    }
    std::string extra;
    if (words >> extra) return fail("unexpected '" + extra + "'");
    out->push_back(step);
  }
  return true;
}

bool LoadScript(const std::string& path, std::vector<ScriptStep>* out, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    *error = "cannot read script " + path;
    return false;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseScript(ss.str(), path, out, error);
}

}  // namespace boomdamp::hmi
