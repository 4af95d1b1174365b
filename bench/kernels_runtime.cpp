#include <benchmark/benchmark.h>

#include <memory>
#include <mutex>

#include "haptics/runtime/latest_value.h"
#include "haptics/runtime/period_stats.h"

namespace {

struct Pose {
  double values[7] = {};
};

void BM_SnapshotExchangeRead(benchmark::State& state) {
  sb::haptics::SnapshotExchange<Pose> ex;
  ex.publish(std::make_shared<const Pose>());
  for (auto _ : state) {
    benchmark::DoNotOptimize(ex.latest());
  }
}
BENCHMARK(BM_SnapshotExchangeRead);

void BM_MutexSharedPtrRead(benchmark::State& state) {  // the baseline
  std::mutex m;
  auto p = std::make_shared<const Pose>();
  for (auto _ : state) {
    std::shared_ptr<const Pose> copy;
    {
      std::lock_guard lock(m);
      copy = p;
    }
    benchmark::DoNotOptimize(copy.get());
  }
}
BENCHMARK(BM_MutexSharedPtrRead);

void BM_SeqLockRoundTrip(benchmark::State& state) {
  sb::haptics::SeqLock<Pose> lock;
  Pose p;
  for (auto _ : state) {
    lock.store(p);
    benchmark::DoNotOptimize(lock.load());
  }
}
BENCHMARK(BM_SeqLockRoundTrip);

void BM_PeriodStatsRecord(benchmark::State& state) {
  auto stats = std::make_unique<sb::haptics::PeriodStats>();
  std::int64_t i = 0;
  for (auto _ : state) {
    stats->record(i % 50'000, 1'000'000, 20'000, false, true);
    ++i;
  }
}
BENCHMARK(BM_PeriodStatsRecord);

}  // namespace
