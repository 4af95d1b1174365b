// Wait-free hand-off of the newest value from one thread to another.
//
// The simulation publishes immutable snapshots; the haptic loop (>= 1 kHz) and the renderer read
// the newest one without ever blocking, allocating or taking a mutex (DESIGN.md, "Threads and
// hand-offs"). Three primitives:
//
// - TripleBuffer<T>: one writer, one reader, both wait-free (one atomic exchange each). The
//   reader gets a reference to a whole value that the writer will not touch until the reader
//   moves on, so T may be large or hold pointers.
// - SnapshotExchange<T>: a TripleBuffer of std::shared_ptr<const T>. The writer publishes
//   immutable snapshots; the reader borrows the newest without touching its reference count, and
//   the old snapshots are released on the writer's thread, never on the reader's, so a haptic
//   loop reading it never frees memory. One exchange per reading thread.
// - SeqLock<T>: one writer, any number of readers, for small trivially copyable values (a pose,
//   a force). The writer is wait-free; a reader retries while a write is in progress, and
//   try_read bounds the retries for real-time callers. All words are accessed atomically, so the
//   primitive is data-race free in the C++ memory model (and clean under ThreadSanitizer).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <memory>
#include <type_traits>
#include <utility>

namespace sb::haptics {

template <class T>
class TripleBuffer {
 public:
  TripleBuffer() = default;
  explicit TripleBuffer(const T& initial) : slots_{initial, initial, initial} {}
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  // Writer thread: the slot to fill before publish(). Its old content is whatever was there.
  T& back() noexcept { return slots_[back_]; }

  // Writer thread: makes back() the newest value and hands the writer a free slot.
  void publish() noexcept {
    back_ = state_.exchange(back_ | kFresh, std::memory_order_acq_rel) & kIndexMask;
  }

  // Writer thread: convenience for back() = value; publish().
  template <class U>
  void publish(U&& value) {
    back() = std::forward<U>(value);
    publish();
  }

  // Reader thread: takes the newest published value if there is one newer than the last, and
  // returns the reader's current value. The reference stays valid until the next call.
  const T& read() noexcept {
    if (state_.load(std::memory_order_relaxed) & kFresh) {
      front_ = state_.exchange(front_, std::memory_order_acq_rel) & kIndexMask;
      ++reads_fresh_;
    }
    return slots_[front_];
  }

  // Reader thread: the value last returned by read(), without looking for a newer one.
  const T& current() const noexcept { return slots_[front_]; }

  // Reader thread: how many read() calls found a newer value.
  std::uint64_t fresh_reads() const noexcept { return reads_fresh_; }

 private:
  static constexpr std::uint32_t kIndexMask = 0x3;
  static constexpr std::uint32_t kFresh = 0x4;

  std::array<T, 3> slots_{};
  // Writer-owned, reader-owned, and the shared middle index with its freshness bit. Keep the
  // two sides on separate cache lines.
  alignas(64) std::uint32_t back_ = 0;
  alignas(64) std::uint32_t front_ = 1;
  std::uint64_t reads_fresh_ = 0;
  alignas(64) std::atomic<std::uint32_t> state_{2};
};

template <class T>
class SnapshotExchange {
 public:
  using Ptr = std::shared_ptr<const T>;

  // Writer thread. The slot being overwritten held a snapshot that the reader has given up, so
  // its release (and a possible free) happens here, on the writer's thread.
  void publish(Ptr snapshot) { buffer_.publish(std::move(snapshot)); }

  // Reader thread: the newest snapshot, or nullptr before the first publish. The pointer stays
  // valid until the reader's next call to latest(). Wait-free; never frees.
  const T* latest() noexcept { return buffer_.read().get(); }

 private:
  TripleBuffer<Ptr> buffer_;
};

template <class T>
class SeqLock {
  static_assert(std::is_trivially_copyable_v<T>, "SeqLock holds trivially copyable values");

 public:
  SeqLock() { store(T{}); }
  explicit SeqLock(const T& initial) { store(initial); }
  SeqLock(const SeqLock&) = delete;
  SeqLock& operator=(const SeqLock&) = delete;

  // The single writer thread. Wait-free.
  void store(const T& value) noexcept {
    Words w{};
    std::memcpy(w.data(), static_cast<const void*>(&value), sizeof(T));
    // No standalone fences (ThreadSanitizer does not model them): each word is a release store,
    // so a reader that acquires any new word also sees the odd sequence number stored before it.
    const std::uint64_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    for (std::size_t i = 0; i < kWords; ++i) {
      words_[i].store(w[i], std::memory_order_release);
    }
    seq_.store(s + 2, std::memory_order_release);
  }

  // Any thread. Retries while a write is in progress.
  T load() const noexcept {
    T out;
    while (!try_read(out)) {
    }
    return out;
  }

  // Any thread. Makes at most max_attempts tries; returns false (out untouched) when every one
  // overlapped a write. Real-time readers call this and keep their previous value on false.
  bool try_read(T& out, int max_attempts = 64) const noexcept {
    for (int attempt = 0; attempt < max_attempts; ++attempt) {
      const std::uint64_t s1 = seq_.load(std::memory_order_acquire);
      if (s1 & 1U) {
        continue;
      }
      Words w{};
      for (std::size_t i = 0; i < kWords; ++i) {
        w[i] = words_[i].load(std::memory_order_acquire);
      }
      // Ordered after the acquire loads above: a word from a newer write shows a newer sequence.
      if (seq_.load(std::memory_order_relaxed) == s1) {
        std::memcpy(static_cast<void*>(&out), w.data(), sizeof(T));
        return true;
      }
    }
    return false;
  }

  // Number of completed stores.
  std::uint64_t version() const noexcept { return seq_.load(std::memory_order_acquire) / 2; }

 private:
  static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;
  using Words = std::array<std::uint64_t, kWords>;

  alignas(64) std::atomic<std::uint64_t> seq_{0};
  std::array<std::atomic<std::uint64_t>, kWords> words_{};
};

}  // namespace sb::haptics
