// The helper threads of the metaball polygoniser: work_pool.h.
#include "modeling/metaballs/work_pool.h"

#include <cstdint>
#include <mutex>

namespace sb::modeling::metaballs::detail {

namespace {

class WorkPool {
 public:
  static WorkPool& instance() {
    static WorkPool* pool = new WorkPool;  // never destroyed: its threads outlive main
    return *pool;
  }

  // Runs call(ctx, i) for every i in [0, n) on the calling thread and up to `helpers` pool
  // threads, `grain` consecutive items at a time; false (nothing run) when the pool is busy or
  // n does not fit its 32-bit range.
  bool try_run(std::size_t n, std::size_t helpers, std::size_t grain,
               void (*call)(void*, std::size_t), void* ctx) {
    if (n > kMaxItems) {
      return false;
    }
    std::unique_lock<std::mutex> lock(busy_, std::try_to_lock);
    if (!lock.owns_lock()) {
      return false;
    }
    helpers = std::min<std::size_t>(helpers, kMaxHelpers);
    const std::uint64_t before = ctl_.load(std::memory_order_relaxed) >> 32;
    while (threads_.size() < helpers) {
      threads_.emplace_back([this, before] { helper_loop(before); });
    }
    call_ = call;
    ctx_ = ctx;
    grain_ = std::max<std::size_t>(grain, 1);
    range_.store(static_cast<std::uint64_t>(n) << 32, std::memory_order_relaxed);
    done_.store(0, std::memory_order_relaxed);
    const std::uint64_t gen = before + 1;
    ctl_.store(gen << 32 | static_cast<std::uint64_t>(helpers) << 16, std::memory_order_release);
    ctl_.notify_all();
    work(false);
    const std::uint64_t old = ctl_.fetch_or(kClosed, std::memory_order_acq_rel);
    const auto joined = static_cast<std::uint32_t>(old & kJoinedMask);
    for (std::uint32_t d = done_.load(std::memory_order_acquire); d != joined;
         d = done_.load(std::memory_order_acquire)) {
      done_.wait(d, std::memory_order_acquire);
    }
    return true;
  }

 private:
  // ctl_: generation << 32 | closed << 31 | helpers allowed << 16 | helpers joined.
  static constexpr std::uint64_t kClosed = std::uint64_t{1} << 31;
  static constexpr std::uint64_t kJoinedMask = 0xFFFF;
  static constexpr std::size_t kMaxHelpers = 63;
  static constexpr std::size_t kMaxItems = 0xFFFFFFFFu;  // range_ holds two 32-bit ends

  // Runs items until none is left: from the front of the range (the caller, and every other
  // helper) or from its back (the first helper, every other one). With two threads each runs a
  // contiguous run of the items, the caller the first ones and the helper the last, wherever
  // they meet; the parallel phases list blocks in the same (index) order, so a block's data and
  // its neighbours' are mostly made and then read again on the same core. Handing items out
  // alternately instead (one counter) made the cores read each other's results all the time:
  // at 100 primitives and 64^3 the same items took 1.5 times as long on two threads as on one.
  void work(bool from_back) {
    const std::size_t grain = grain_;
    const auto call = call_;
    void* const ctx = ctx_;
    std::uint64_t r = range_.load(std::memory_order_relaxed);
    for (;;) {
      const std::uint64_t front = r & 0xFFFFFFFFu;
      const std::uint64_t back = r >> 32;
      if (front >= back) {
        return;
      }
      const std::uint64_t take = std::min<std::uint64_t>(grain, back - front);
      const std::uint64_t next =
          from_back ? (front | (back - take) << 32) : ((front + take) | back << 32);
      if (!range_.compare_exchange_weak(r, next, std::memory_order_relaxed)) {
        continue;  // r holds the range now
      }
      const std::size_t first = from_back ? back - take : front;
      for (std::size_t j = first; j < first + take; ++j) {
        call(ctx, j);
      }
      r = range_.load(std::memory_order_relaxed);
    }
  }

  void helper_loop(std::uint64_t seen) {
    for (;;) {
      std::uint64_t c = ctl_.load(std::memory_order_acquire);
      while ((c >> 32) == seen) {
        ctl_.wait(c, std::memory_order_acquire);
        c = ctl_.load(std::memory_order_acquire);
      }
      seen = c >> 32;
      while ((c >> 32) == seen && (c & kClosed) == 0 && (c & kJoinedMask) < ((c >> 16) & 0x7FFF)) {
        if (ctl_.compare_exchange_weak(c, c + 1, std::memory_order_acq_rel,
                                       std::memory_order_acquire)) {
          work((c & kJoinedMask) % 2 == 0);
          done_.fetch_add(1, std::memory_order_release);
          done_.notify_one();
          break;
        }
      }
    }
  }

  std::mutex busy_;
  std::vector<std::thread> threads_;
  std::atomic<std::uint64_t> ctl_{0};
  std::atomic<std::uint32_t> done_{0};
  // The items not handed out yet, [front, back) as front | back << 32, alone on its cache line
  // (it goes back and forth between the cores at every hand-out).
  alignas(64) std::atomic<std::uint64_t> range_{0};
  alignas(64) void (*call_)(void*, std::size_t) = nullptr;
  void* ctx_ = nullptr;
  std::size_t grain_ = 1;
};

}  // namespace

bool run_on_helpers(std::size_t n, std::size_t helpers, std::size_t grain,
                    void (*call)(void*, std::size_t), void* ctx) {
  return WorkPool::instance().try_run(n, helpers, grain, call, ctx);
}

}  // namespace sb::modeling::metaballs::detail
