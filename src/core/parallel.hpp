#pragma once
// Thread-count-independent parallel helpers.
//
// grainlab promises bitwise identical results for any thread count. Loops that write only their
// own element are safe as they are; reductions are not, because a parallel reduction adds in an
// order that depends on the number of threads. deterministic_sum splits the range into blocks of a
// fixed size (independent of the thread count), sums each block in order, then adds the block sums
// in order: the same additions in the same order whatever the number of threads.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <stdexcept>
#include <vector>

namespace grainlab {

inline constexpr std::size_t kReductionBlock = 2048;

// Loops shorter than this run on one thread: below it the fork-join costs more than the work.
// Results do not depend on it (every parallel loop is thread-count independent).
inline constexpr std::size_t kParallelMin = 1024;

// A loop over `items` in chunks of `chunk`, shared by the threads of a parallel region: each
// thread first takes the chunks of its own contiguous range from the front (the locality of a
// static split: a thread walks neighbouring memory, whose partners it has just read), then what
// is left of the other threads' ranges from their back. On a shared machine one core often runs
// a third slower than the other for seconds at a time: with a static split the other then waits
// at the end of every pass (4-15% of two threads' samples, docs/performance.md), and with a
// plain dynamic schedule the threads' chunks interleave. Which thread computes a chunk never
// changes its result, so a loop whose items write only their own elements (or their own block's
// sums) keeps its bits for any thread count.
//
//   ChunkSchedule sched(n, 2048);
//   #pragma omp parallel if (n >= kParallelMin)
//   for (std::size_t i : sched.items()) { ... }
//
// A schedule is made before its region and used once. It holds no heap memory. Outside a region
// (or in a region of one thread) the one thread takes every chunk, in order from the front of
// its own range and then from the back of the others'.
class ChunkSchedule {
 public:
  static constexpr int kMaxRanges = 64;  // threads beyond this many only take from the back

  ChunkSchedule(std::size_t items, std::size_t chunk) : items_(items), chunk_(std::max<std::size_t>(chunk, 1)) {
    const std::size_t chunks = (items_ + chunk_ - 1) / chunk_;
    if (chunks > 0xffffffffu) throw std::length_error("ChunkSchedule: more than 2^32 - 1 chunks");
    const std::size_t threads = static_cast<std::size_t>(std::max(omp_get_max_threads(), 1));
    ranges_ = static_cast<int>(std::min({threads, static_cast<std::size_t>(kMaxRanges), std::max<std::size_t>(chunks, 1)}));
    for (int r = 0; r < ranges_; ++r) {
      const std::uint64_t front = chunks * static_cast<std::size_t>(r) / static_cast<std::size_t>(ranges_);
      const std::uint64_t back = chunks * static_cast<std::size_t>(r + 1) / static_cast<std::size_t>(ranges_);
      range_[r].fb.store((front << 32) | back, std::memory_order_relaxed);
    }
  }
  ChunkSchedule(const ChunkSchedule&) = delete;
  ChunkSchedule& operator=(const ChunkSchedule&) = delete;

  // This thread's items: `for (std::size_t i : sched.items())`.
  class Items {
   public:
    struct Iterator {
      ChunkSchedule* s;
      int thread = omp_get_thread_num();
      int k = 0;  // where the thread takes from: 0 its own range, k > 0 the range k after it
      std::size_t i = 0, end = 0;
      bool done = false;
      std::size_t operator*() const { return i; }
      Iterator& operator++() {
        if (++i == end) done = !s->next(thread, k, i, end);
        return *this;
      }
      bool operator==(std::default_sentinel_t) const { return done; }
    };
    explicit Items(ChunkSchedule& s) : s_(s) {}
    Iterator begin() {
      Iterator it{&s_};
      it.done = !s_.next(it.thread, it.k, it.i, it.end);
      return it;
    }
    std::default_sentinel_t end() const { return {}; }

   private:
    ChunkSchedule& s_;
  };
  Items items() { return Items(*this); }

 private:
  // The next chunk [begin, end) for a thread: the front of its own range while there is one
  // (k = 0), then the backs of the others in turn; false when none is left anywhere.
  bool next(int thread, int& k, std::size_t& begin, std::size_t& end) {
    std::uint32_t chunk = 0;
    if (k == 0) {
      if (thread < ranges_ && take(range_[thread], true, chunk)) return found(chunk, begin, end);
      k = 1;
    }
    for (; k <= ranges_; ++k)
      if (take(range_[(thread + k) % ranges_], false, chunk)) return found(chunk, begin, end);
    return false;
  }

  struct alignas(64) Slot {
    std::atomic<std::uint64_t> fb{0};  // front chunk << 32 | end chunk: [front, end) still to take
  };

  // Takes a chunk from the front or the back of a range; false when the range is empty.
  static bool take(Slot& r, bool front, std::uint32_t& chunk) {
    std::uint64_t v = r.fb.load(std::memory_order_relaxed);
    for (;;) {
      const auto f = static_cast<std::uint32_t>(v >> 32), b = static_cast<std::uint32_t>(v);
      if (f >= b) return false;
      const std::uint64_t w = front ? (static_cast<std::uint64_t>(f + 1) << 32) | b : (v & ~std::uint64_t{0xffffffff}) | (b - 1);
      // The region's closing barrier orders the chunks' writes; the claim itself needs no order.
      if (r.fb.compare_exchange_weak(v, w, std::memory_order_relaxed)) {
        chunk = front ? f : b - 1;
        return true;
      }
    }
  }

  bool found(std::uint32_t chunk, std::size_t& begin, std::size_t& end) const {
    begin = chunk * chunk_;
    end = std::min(items_, begin + chunk_);
    return true;
  }

  std::size_t items_, chunk_;
  int ranges_ = 1;
  Slot range_[kMaxRanges];
};

template <class T, class F>
T deterministic_sum(std::size_t n, T zero, F&& term) {
  const std::size_t blocks = (n + kReductionBlock - 1) / kReductionBlock;
  if (blocks <= 1) {
    T s = zero;
    for (std::size_t i = 0; i < n; ++i) s += term(i);
    return s;
  }
  std::vector<T> partial(blocks, zero);
  ChunkSchedule sched(blocks, 1);
#pragma omp parallel if (blocks > 1)
  for (std::size_t b : sched.items()) {
    T s = zero;
    const std::size_t end = std::min(n, (b + 1) * kReductionBlock);
    for (std::size_t i = b * kReductionBlock; i < end; ++i) s += term(i);
    partial[b] = s;
  }
  T total = zero;
  for (const T& p : partial) total += p;
  return total;
}

// Maximum is order-independent, so an OpenMP reduction is already deterministic.
template <class F>
double parallel_max(std::size_t n, double init, F&& term) {
  double m = init;
#pragma omp parallel for schedule(static) reduction(max : m) if(n >= kParallelMin)
  for (std::size_t i = 0; i < n; ++i) m = std::max(m, static_cast<double>(term(i)));
  return m;
}

}  // namespace grainlab
