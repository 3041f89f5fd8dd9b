// simd/targets.h
// Which Highway target the dynamic dispatch runs, and a way to force a lower one so that
// scalar, SSE4, AVX2 and AVX-512 kernels can be compared on one machine.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace ul::simd {

/// Name of the target HWY_DYNAMIC_DISPATCH picks now ("AVX3", "AVX2", "SSE4", "EMU128",
/// "SCALAR"), taking a ForceTarget() into account.
std::string DispatchedTargetName();

/// Names of every target compiled into this binary and supported by this CPU, best first.
std::vector<std::string> AvailableTargetNames();

/// Restricts dispatch to `name` (case-insensitive, as listed by AvailableTargetNames(), also
/// "avx512" for AVX3 and "sse4"/"avx2"/"scalar"); "" or "best" restores the default. Returns
/// false (and changes nothing) when the target is not available. Not thread-safe: call before
/// starting work. The environment variable UL_SIMD_TARGET is applied by ApplySimdTargetFromEnv().
bool ForceTarget(std::string_view name);

/// Applies UL_SIMD_TARGET when set; returns false when it names an unavailable target.
bool ApplySimdTargetFromEnv();

}  // namespace ul::simd
