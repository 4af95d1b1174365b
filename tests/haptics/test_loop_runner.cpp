// The loop runner on the virtual clock: exact schedules, statistics and overrun handling
// without any dependence on how busy the machine is.
#include <gtest/gtest.h>

#include <stdexcept>
#include <thread>
#include <vector>

#include "haptics/runtime/loop_runner.h"

namespace sb::haptics {
namespace {

TEST(LoopRunner, RejectsBadRates) {
  VirtualClock clock;
  EXPECT_THROW(LoopRunner(clock, LoopConfig{.rate_hz = 0.0}), std::invalid_argument);
  EXPECT_THROW(LoopRunner(clock, LoopConfig{.rate_hz = -5.0}), std::invalid_argument);
  EXPECT_THROW(LoopRunner(clock, LoopConfig{.rate_hz = 1e9}), std::invalid_argument);
}

TEST(LoopRunner, RunsOnAnExactScheduleOnTheVirtualClock) {
  VirtualClock clock(1'000);
  LoopRunner loop(clock, LoopConfig{.rate_hz = 1000.0});
  std::vector<std::int64_t> starts;
  loop.run(
      [&](const TickInfo& t) {
        starts.push_back(t.start_ns);
        EXPECT_EQ(t.scheduled_ns, t.start_ns);
        EXPECT_EQ(t.period_ns, 1'000'000);
        EXPECT_FALSE(t.overran);
        return true;
      },
      5);
  ASSERT_EQ(starts.size(), 5U);
  for (std::size_t i = 0; i < starts.size(); ++i) {
    EXPECT_EQ(starts[i], 1'000 + static_cast<std::int64_t>(i + 1) * 1'000'000);
  }
  const auto s = loop.summary();
  EXPECT_EQ(s.ticks, 5U);
  EXPECT_EQ(s.missed_deadlines, 0U);
  EXPECT_DOUBLE_EQ(s.on_time_fraction, 1.0);
  EXPECT_DOUBLE_EQ(s.lateness_max_us, 0.0);
  EXPECT_DOUBLE_EQ(s.period_p50_us, 1000.0);
}

TEST(LoopRunner, CountsAnOverrunDropsMissedSlotsAndTellsTheNextTick) {
  VirtualClock clock;
  LoopRunner loop(clock, LoopConfig{.rate_hz = 1000.0});
  std::vector<TickInfo> seen;
  loop.run(
      [&](const TickInfo& t) {
        seen.push_back(t);
        if (t.index == 2) {
          clock.advance_ns(5'500'000);  // a 5.5 ms stall inside tick 2
        }
        return true;
      },
      6);
  ASSERT_EQ(seen.size(), 6U);
  EXPECT_FALSE(seen[2].overran);
  EXPECT_TRUE(seen[3].overran);
  EXPECT_FALSE(seen[4].overran);
  // Tick 3 is not a burst: it starts at the first slot after the stall, late by < 1 period.
  EXPECT_GE(seen[3].start_ns, seen[2].start_ns + 5'500'000);
  EXPECT_LT(seen[3].start_ns - seen[3].scheduled_ns, 1'000'000);
  const auto s = loop.summary();
  EXPECT_EQ(s.ticks, 6U);
  EXPECT_GE(s.skipped_ticks, 4U);
  EXPECT_EQ(s.missed_deadlines, 1U + s.skipped_ticks);
  EXPECT_LT(s.on_time_fraction, 1.0);
}

TEST(LoopRunner, StopsWhenTheTickSaysSoOrWhenAskedFromAnotherThread) {
  VirtualClock clock;
  LoopRunner loop(clock, LoopConfig{.rate_hz = 2000.0});
  int n = 0;
  loop.run([&](const TickInfo&) { return ++n < 3; });
  EXPECT_EQ(n, 3);

  SteadyClock steady;
  LoopRunner live(steady, LoopConfig{.rate_hz = 1000.0, .wait = WaitStrategy::kSleep});
  std::atomic<int> ticks{0};
  std::thread stopper([&] {
    while (ticks.load() < 10) {
      std::this_thread::yield();
    }
    live.request_stop();
  });
  live.run([&](const TickInfo&) {
    ticks.fetch_add(1);
    return true;
  });
  stopper.join();
  EXPECT_GE(ticks.load(), 10);
}

TEST(DurationHistogram, QuantilesAreExactToTheMicrosecond) {
  DurationHistogram h;
  for (int i = 1; i <= 1000; ++i) {
    h.record_ns(static_cast<std::int64_t>(i) * 1000 - 500);  // 0.5 us .. 999.5 us
  }
  EXPECT_EQ(h.count(), 1000U);
  EXPECT_DOUBLE_EQ(h.quantile_us(0.5), 500.0);
  EXPECT_DOUBLE_EQ(h.quantile_us(0.99), 990.0);
  EXPECT_NEAR(h.quantile_us(1.0), 999.5, 1e-9);
  h.record_ns(3'000'000'000);  // beyond the last bin
  EXPECT_NEAR(h.quantile_us(1.0), 3e6, 1e-6);
}

}  // namespace
}  // namespace sb::haptics
