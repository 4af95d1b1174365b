// The helper threads of the metaball polygoniser's parallel phases (polygonise.h, "Threading"):
// shared by every polygonisation in the process, started when first asked for and never stopped
// (a one-shot polygonise() call would otherwise start and join a thread per phase: six per call,
// each a clone and a wait on a thread that a busy machine may not schedule for a while). One job
// at a time: a caller that finds the pool busy (another thread's polygonisation) starts its own
// threads for that phase. A job is open until the caller has run out of items; a helper that
// wakes after that does not join it, so the caller only ever waits for helpers that are running
// items.
//
// Internal to modeling/metaballs. Any thread may call; the items' function must not throw.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <type_traits>
#include <vector>

namespace sb::modeling::metaballs::detail {

// Runs call(ctx, i) for every i in [0, n) on the calling thread and up to `helpers` of the shared
// threads, `grain` consecutive items at a time: the caller from the front of the range, the first
// helper from its back (with two threads each runs a contiguous run of the items, wherever they
// meet; the parallel phases list blocks in index order, so a block's data and its neighbours'
// are mostly made and then read again on the same core). False, nothing run, when the threads
// are busy with another caller's job or n does not fit their 32-bit range.
bool run_on_helpers(std::size_t n, std::size_t helpers, std::size_t grain,
                    void (*call)(void*, std::size_t), void* ctx);

// Runs fn(i) for i in [0, n) on up to `threads` threads (the caller's included), handing out
// `grain` consecutive items at a time (more than 1 where most items are tiny: each hand-out is an
// atomic add on a line both cores write). fn must not throw. Which thread runs which i does not
// matter: each i writes only its own outputs.
template <class Fn>
void parallel_for(std::size_t n, int threads, Fn&& fn, std::size_t grain = 1) {
  const std::size_t t = std::min<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), n);
  if (t <= 1) {
    for (std::size_t i = 0; i < n; ++i) {
      fn(i);
    }
    return;
  }
  using F = std::remove_reference_t<Fn>;
  auto call = [](void* ctx, std::size_t i) { (*static_cast<F*>(ctx))(i); };
  if (run_on_helpers(n, t - 1, grain, call, const_cast<void*>(static_cast<const void*>(&fn)))) {
    return;
  }
  std::atomic<std::size_t> next{0};
  auto work = [&]() {
    for (;;) {
      const std::size_t i = next.fetch_add(1, std::memory_order_relaxed);
      if (i >= n) {
        return;
      }
      fn(i);
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(t - 1);
  for (std::size_t k = 1; k < t; ++k) {
    pool.emplace_back(work);
  }
  work();
  for (auto& th : pool) {
    th.join();
  }
}

}  // namespace sb::modeling::metaballs::detail
