// Tests simd/targets: forcing each available target makes it the dispatched one, and an
// unknown name is refused without changing the choice.
#include "simd/targets.h"

#include <gtest/gtest.h>

namespace ul::simd {
namespace {

TEST(SimdTargetsTest, ForceEachAvailableTarget) {
  const auto names = AvailableTargetNames();
  ASSERT_FALSE(names.empty());
  for (const auto& name : names) {
    ASSERT_TRUE(ForceTarget(name)) << name;
    EXPECT_EQ(DispatchedTargetName(), name);
  }
  ASSERT_TRUE(ForceTarget("best"));
  EXPECT_EQ(DispatchedTargetName(), names.front());
}

TEST(SimdTargetsTest, UnknownTargetIsRefused) {
  ASSERT_TRUE(ForceTarget("best"));
  const std::string before = DispatchedTargetName();
  EXPECT_FALSE(ForceTarget("no-such-isa"));
  EXPECT_EQ(DispatchedTargetName(), before);
}

}  // namespace
}  // namespace ul::simd
