#include <gtest/gtest.h>

#include "haptics/runtime/clock.h"

namespace sb::haptics {
namespace {

TEST(VirtualClock, MovesOnlyWhenMovedAndNeverBackward) {
  VirtualClock clock(100);
  EXPECT_TRUE(clock.is_virtual());
  EXPECT_EQ(clock.now_ns(), 100);
  clock.sleep_until_ns(250);
  EXPECT_EQ(clock.now_ns(), 250);
  clock.sleep_until_ns(200);  // in the past: no effect
  EXPECT_EQ(clock.now_ns(), 250);
  clock.advance_ns(50);
  EXPECT_EQ(clock.now_ns(), 300);
  clock.advance_ns(-10);
  EXPECT_EQ(clock.now_ns(), 300);
}

TEST(SteadyClock, IsMonotonicAndSleepsAtLeastUntilTheDeadline) {
  SteadyClock clock;
  EXPECT_FALSE(clock.is_virtual());
  const auto t0 = clock.now_ns();
  const auto deadline = t0 + 2'000'000;
  clock.sleep_until_ns(deadline);
  const auto t1 = clock.now_ns();
  EXPECT_GE(t1, deadline);
  EXPECT_GE(clock.now_ns(), t1);
}

}  // namespace
}  // namespace sb::haptics
