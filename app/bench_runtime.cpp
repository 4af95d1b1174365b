// Figures of the runtime core: how well the loop runner keeps a 1 kHz and a 4 kHz rate with a
// plain absolute sleep (the baseline) and with sleep-then-spin, and what reading the newest
// snapshot costs through the wait-free exchange against a mutex-guarded shared_ptr copy.
#include <chrono>
#include <memory>
#include <mutex>

#include "app/bench.h"
#include "haptics/runtime/latest_value.h"
#include "haptics/runtime/loop_runner.h"

namespace sb::app {
namespace {

haptics::LoopSummary run_loop(double rate_hz, haptics::WaitStrategy wait, double duration_s) {
  haptics::SteadyClock clock;
  haptics::LoopConfig cfg;
  cfg.rate_hz = rate_hz;
  cfg.wait = wait;
  haptics::LoopRunner loop(clock, cfg);
  volatile double sink = 0.0;
  const auto ticks = static_cast<std::uint64_t>(duration_s * rate_hz);
  loop.run(
      [&](const haptics::TickInfo& t) {
        // A token amount of work, about what a force law on a snapshot costs.
        double acc = 0.0;
        for (int i = 0; i < 200; ++i) {
          acc += static_cast<double>(t.index + static_cast<std::uint64_t>(i)) * 1e-9;
        }
        sink = sink + acc;
        return true;
      },
      ticks);
  return loop.summary();
}

struct Payload {
  double values[64] = {};
};

template <class Fn>
double ns_per_call(Fn&& fn, int iterations) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < iterations; ++i) {
    fn();
  }
  const auto t1 = std::chrono::steady_clock::now();
  return std::chrono::duration<double, std::nano>(t1 - t0).count() / iterations;
}

}  // namespace

std::vector<Figure> bench_runtime(const BenchOptions& options) {
  std::vector<Figure> out;
  for (const double rate : {1000.0, 4000.0}) {
    const auto sleep = run_loop(rate, haptics::WaitStrategy::kSleep, options.duration_s);
    const auto spin = run_loop(rate, haptics::WaitStrategy::kSleepThenSpin, options.duration_s);
    const std::string prefix = "runtime.loop_" + std::to_string(static_cast<int>(rate)) + "hz.";
    const double period_us = 1e6 / rate;
    out.push_back(lower_is_better(prefix + "lateness_p50_us", spin.lateness_p50_us, "us",
                                  sleep.lateness_p50_us));
    out.push_back(lower_is_better(prefix + "lateness_p99_us", spin.lateness_p99_us, "us",
                                  sleep.lateness_p99_us, period_us / 10.0));
    out.push_back(lower_is_better(prefix + "lateness_p999_us", spin.lateness_p999_us, "us",
                                  sleep.lateness_p999_us));
    out.push_back(higher_is_better(prefix + "on_time_fraction", spin.on_time_fraction, "fraction",
                                   sleep.on_time_fraction, 0.999));
    out.push_back(lower_is_better(prefix + "missed_deadlines",
                                  static_cast<double>(spin.missed_deadlines), "ticks",
                                  static_cast<double>(sleep.missed_deadlines)));
  }

  // Reading the newest snapshot: wait-free exchange vs. the obvious mutex + shared_ptr copy.
  haptics::SnapshotExchange<Payload> exchange;
  exchange.publish(std::make_shared<const Payload>());
  std::mutex mutex;
  std::shared_ptr<const Payload> guarded = std::make_shared<const Payload>();
  volatile double sink = 0.0;
  constexpr int kIterations = 2'000'000;
  const double wait_free_ns = ns_per_call(
      [&] { sink = sink + exchange.latest()->values[0]; }, kIterations);
  const double mutex_ns = ns_per_call(
      [&] {
        std::shared_ptr<const Payload> copy;
        {
          std::lock_guard lock(mutex);
          copy = guarded;
        }
        sink = sink + copy->values[0];
      },
      kIterations);
  out.push_back(lower_is_better("runtime.exchange_read.ns", wait_free_ns, "ns", mutex_ns));
  return out;
}

}  // namespace sb::app
