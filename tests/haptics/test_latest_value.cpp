// The wait-free exchanges: values are never torn, the newest value wins, and a snapshot the
// reader holds stays alive and unchanged until the reader moves on. The threaded tests are the
// ones the ThreadSanitizer build runs.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "haptics/runtime/latest_value.h"

namespace sb::haptics {
namespace {

// Every word derives from the sequence number, so a torn value is detectable.
struct Stamped {
  std::uint64_t seq = 0;
  std::uint64_t words[15] = {};

  static Stamped make(std::uint64_t s) {
    Stamped v;
    v.seq = s;
    for (std::uint64_t i = 0; i < 15; ++i) {
      v.words[i] = s * 2654435761ULL + i;
    }
    return v;
  }
  bool consistent() const {
    for (std::uint64_t i = 0; i < 15; ++i) {
      if (words[i] != seq * 2654435761ULL + i) {
        return false;
      }
    }
    return true;
  }
};

TEST(TripleBuffer, ReaderSeesNothingNewUntilPublishThenTheNewest) {
  TripleBuffer<int> tb(0);
  EXPECT_EQ(tb.read(), 0);
  tb.back() = 1;
  EXPECT_EQ(tb.read(), 0);  // not yet published
  tb.publish();
  tb.publish(2);
  tb.publish(3);
  EXPECT_EQ(tb.read(), 3);  // intermediate values are skipped
  EXPECT_EQ(tb.read(), 3);
  EXPECT_EQ(tb.fresh_reads(), 1U);
}

TEST(TripleBuffer, ConcurrentWriterNeverTearsAndSequenceNeverGoesBack) {
  TripleBuffer<Stamped> tb(Stamped::make(0));
  constexpr std::uint64_t kWrites = 200'000;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t s = 1; s <= kWrites; ++s) {
      tb.back() = Stamped::make(s);
      tb.publish();
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0;
  std::uint64_t reads = 0;
  bool torn = false;
  bool backwards = false;
  while (!done.load(std::memory_order_acquire) || reads < 1000) {
    const Stamped& v = tb.read();
    torn |= !v.consistent();
    backwards |= v.seq < last;
    last = v.seq;
    ++reads;
  }
  writer.join();
  EXPECT_FALSE(torn);
  EXPECT_FALSE(backwards);
  EXPECT_EQ(tb.read().seq, kWrites);  // the final value is always delivered
}

TEST(SnapshotExchange, ReaderBorrowsWithoutOwningAndOldSnapshotsAreFreedByTheWriter) {
  SnapshotExchange<Stamped> ex;
  EXPECT_EQ(ex.latest(), nullptr);
  auto first = std::make_shared<const Stamped>(Stamped::make(1));
  std::weak_ptr<const Stamped> watch = first;
  ex.publish(std::move(first));
  const Stamped* held = ex.latest();
  ASSERT_NE(held, nullptr);
  EXPECT_EQ(held->seq, 1U);
  // While the reader holds snapshot 1, the writer publishes more; 1 must stay alive.
  ex.publish(std::make_shared<const Stamped>(Stamped::make(2)));
  ex.publish(std::make_shared<const Stamped>(Stamped::make(3)));
  EXPECT_FALSE(watch.expired());
  EXPECT_EQ(held->seq, 1U);
  EXPECT_EQ(ex.latest()->seq, 3U);
  // The reader moved on; two more publishes recycle every slot, releasing snapshot 1.
  ex.publish(std::make_shared<const Stamped>(Stamped::make(4)));
  ex.publish(std::make_shared<const Stamped>(Stamped::make(5)));
  EXPECT_TRUE(watch.expired());
}

TEST(SnapshotExchange, ConcurrentPublishingNeverShowsATornOrFreedSnapshot) {
  SnapshotExchange<Stamped> ex;
  ex.publish(std::make_shared<const Stamped>(Stamped::make(0)));
  constexpr std::uint64_t kWrites = 50'000;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t s = 1; s <= kWrites; ++s) {
      ex.publish(std::make_shared<const Stamped>(Stamped::make(s)));
    }
    done.store(true, std::memory_order_release);
  });
  bool bad = false;
  std::uint64_t last = 0;
  while (!done.load(std::memory_order_acquire)) {
    const Stamped* s = ex.latest();
    bad |= s == nullptr || !s->consistent() || s->seq < last;
    last = s ? s->seq : last;
  }
  writer.join();
  EXPECT_FALSE(bad);
  EXPECT_EQ(ex.latest()->seq, kWrites);
}

TEST(SeqLock, ManyReadersNeverSeeATornValue) {
  SeqLock<Stamped> lock(Stamped::make(0));
  constexpr std::uint64_t kWrites = 200'000;
  std::atomic<bool> done{false};
  std::atomic<int> torn{0};
  std::atomic<std::uint64_t> reads{0};
  std::atomic<int> started{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 2; ++r) {
    readers.emplace_back([&] {
      std::uint64_t last = 0;
      std::uint64_t mine = 0;
      started.fetch_add(1);
      while (!done.load(std::memory_order_acquire) || mine < 100) {
        Stamped v;
        if (lock.try_read(v)) {
          if (!v.consistent() || v.seq < last) {
            torn.fetch_add(1);
          }
          last = v.seq;
          ++mine;
          reads.fetch_add(1, std::memory_order_relaxed);
        }
      }
    });
  }
  while (started.load() < 2) {
    std::this_thread::yield();
  }
  for (std::uint64_t s = 1; s <= kWrites; ++s) {
    lock.store(Stamped::make(s));
  }
  done.store(true, std::memory_order_release);
  for (auto& t : readers) {
    t.join();
  }
  EXPECT_EQ(torn.load(), 0);
  EXPECT_GT(reads.load(), 0U);
  EXPECT_EQ(lock.load().seq, kWrites);
  EXPECT_EQ(lock.version(), kWrites + 1);  // the constructor's store counts too
}

TEST(SeqLock, TryReadLeavesTheOutputUntouchedWhenItGivesUp) {
  SeqLock<Stamped> lock(Stamped::make(7));
  Stamped out = Stamped::make(99);
  EXPECT_FALSE(lock.try_read(out, 0));
  EXPECT_EQ(out.seq, 99U);
  EXPECT_TRUE(lock.try_read(out));
  EXPECT_EQ(out.seq, 7U);
}

}  // namespace
}  // namespace sb::haptics
