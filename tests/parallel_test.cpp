// ChunkSchedule (core/parallel.hpp): every item is taken exactly once whatever the team, each
// thread starts at the front of its own range, and a thread left behind has the rest of its range
// taken from the back by the others.
#include <gtest/gtest.h>
#include <omp.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "core/parallel.hpp"

using namespace grainlab;

namespace {

// Runs one schedule over `items` in a team of `team` threads, with `ranges` ranges (the
// thread count the schedule is made for), and counts how often each item was taken.
std::vector<int> taken_counts(std::size_t items, std::size_t chunk, int ranges, int team) {
  std::vector<std::atomic<int>> count(items);
  omp_set_num_threads(ranges);
  ChunkSchedule sched(items, chunk);
#pragma omp parallel num_threads(team)
  for (std::size_t i : sched.items()) count[i].fetch_add(1);
  omp_set_num_threads(omp_get_num_procs());
  std::vector<int> out(items);
  for (std::size_t i = 0; i < items; ++i) out[i] = count[i].load();
  return out;
}

}  // namespace

TEST(ChunkSchedule, EveryItemIsTakenExactlyOnceForAnyTeam) {
  for (std::size_t items : {0, 1, 7, 2048, 10001})
    for (std::size_t chunk : {1, 3, 2048})
      for (int ranges : {1, 2, 3})
        for (int team : {1, 2, 3, 5}) {  // fewer, as many and more threads than ranges
          const std::vector<int> c = taken_counts(items, chunk, ranges, team);
          std::size_t wrong = 0;
          for (int k : c) wrong += k != 1;
          EXPECT_EQ(wrong, 0u) << items << " items, chunks of " << chunk << ", " << ranges << " ranges, team of " << team;
        }
}

TEST(ChunkSchedule, OneThreadTakesItsOwnRangeFromTheFrontThenTheOthersFromTheBack) {
  omp_set_num_threads(2);
  ChunkSchedule sched(8, 1);  // ranges [0, 4) and [4, 8)
  std::vector<std::size_t> order;
  for (std::size_t i : sched.items()) order.push_back(i);  // outside a region: thread 0 alone
  omp_set_num_threads(omp_get_num_procs());
  EXPECT_EQ(order, (std::vector<std::size_t>{0, 1, 2, 3, 7, 6, 5, 4}));
}

TEST(ChunkSchedule, AThreadLeftBehindHasTheRestOfItsRangeTakenByTheOther) {
  // Thread 0 holds its first chunk until thread 1 has taken one of thread 0's range; thread 1
  // holds its last own chunk until thread 0 has taken its first (so that neither can run through
  // everything before the other starts). Each wait gives up after 10 s, and the test then fails.
  omp_set_num_threads(2);
  ChunkSchedule sched(8, 1);  // ranges [0, 4) and [4, 8)
  std::atomic<int> taker[8];
  for (auto& t : taker) t.store(-1);
  std::atomic<bool> started{false}, stolen{false};
  std::atomic<int> first[2] = {-1, -1};
  auto wait_for = [](const std::atomic<bool>& flag) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!flag.load() && std::chrono::steady_clock::now() < until) std::this_thread::yield();
  };
#pragma omp parallel num_threads(2)
  {
    const int t = omp_get_thread_num();
    for (std::size_t i : sched.items()) {
      taker[i].store(t);
      int none = -1;
      first[t].compare_exchange_strong(none, static_cast<int>(i));
      if (t == 0 && first[0].load() == static_cast<int>(i)) {
        started.store(true);
        wait_for(stolen);
      }
      if (t == 1 && i == 7) wait_for(started);
      if (t == 1 && i < 4) stolen.store(true);
    }
  }
  omp_set_num_threads(omp_get_num_procs());
  EXPECT_EQ(first[0].load(), 0);  // each starts at the front of its own range
  EXPECT_EQ(first[1].load(), 4);
  EXPECT_TRUE(stolen.load());
  EXPECT_EQ(taker[0].load(), 0);
  EXPECT_EQ(taker[3].load(), 1);  // the back of thread 0's range (1 and 2 go to whichever comes first)
  for (int i = 4; i < 8; ++i) EXPECT_EQ(taker[i].load(), 1) << i;
}
