#include "simd/targets.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdlib>

#include "hwy/highway.h"
#include "hwy/targets.h"

namespace ul::simd {
namespace {

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

// Best (lowest-bit) target that is both compiled and supported.
int64_t BestTarget() {
  const int64_t targets = hwy::SupportedTargets() & HWY_TARGETS;
  return targets & ~(targets - 1);
}

}  // namespace

std::string DispatchedTargetName() { return hwy::TargetName(BestTarget()); }

std::vector<std::string> AvailableTargetNames() {
  std::vector<std::string> names;
  for (int64_t t : hwy::SupportedAndGeneratedTargets()) names.push_back(hwy::TargetName(t));
  return names;
}

bool ForceTarget(std::string_view requested) {
  std::string want = Lower(requested);
  if (want.empty() || want == "best") {
    hwy::SetSupportedTargetsForTest(0);
    hwy::GetChosenTarget().Update(hwy::SupportedTargets());
    return true;
  }
  if (want == "avx512" || want == "avx-512") want = "avx3";
  hwy::SetSupportedTargetsForTest(0);  // choose among the real CPU targets
  for (int64_t t : hwy::SupportedAndGeneratedTargets()) {
    if (Lower(hwy::TargetName(t)) == want) {
      // Keep this target and every worse one (higher bits), so the choice is exactly `t`.
      hwy::SetSupportedTargetsForTest(hwy::SupportedTargets() & ~(t - 1));
      hwy::GetChosenTarget().Update(hwy::SupportedTargets());
      return true;
    }
  }
  hwy::GetChosenTarget().Update(hwy::SupportedTargets());
  return false;
}

bool ApplySimdTargetFromEnv() {
  const char* env = std::getenv("UL_SIMD_TARGET");
  if (env == nullptr || *env == '\0') return true;
  return ForceTarget(env);
}

}  // namespace ul::simd
