// Tests of the geometry layer's parallel loops: every item runs exactly once, whatever the thread
// count, and an exception thrown by an item reaches the caller.

#include "nudge/geometry/parallel.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

namespace nudge::detail {
namespace {

TEST(Parallel, DynamicLoopRunsEveryItemOnce) {
  for (int threads : {1, 2, 3, 8}) {
    for (int n : {0, 1, 5, 97}) {
      std::vector<std::atomic<int>> runs(static_cast<std::size_t>(n));
      parallelForDynamic(n, threads, [&](int i) { ++runs[static_cast<std::size_t>(i)]; });
      for (int i = 0; i < n; ++i)
        EXPECT_EQ(runs[static_cast<std::size_t>(i)], 1) << "item " << i << ", " << threads
                                                        << " threads";
    }
  }
}

TEST(Parallel, DynamicLoopBalancesUnequalItems) {
  // One long item first and four short ones: the long one waits (up to 5 s) until the short
  // ones are done, which the other thread does only if it takes all of them itself (fixed
  // halves would leave two of them behind the long item on its own thread).
  std::atomic<int> short_done{0};
  std::vector<std::thread::id> ran_on(5);
  parallelForDynamic(5, 2, [&](int i) {
    ran_on[static_cast<std::size_t>(i)] = std::this_thread::get_id();
    if (i > 0) {
      ++short_done;
      return;
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (short_done < 4 && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    EXPECT_EQ(short_done, 4) << "the short items waited behind the long one";
  });
  for (int i = 1; i < 5; ++i) EXPECT_NE(ran_on[static_cast<std::size_t>(i)], ran_on[0]) << i;
}

TEST(Parallel, DynamicLoopRethrowsTheFirstError) {
  EXPECT_THROW(parallelForDynamic(10, 2,
                                  [](int i) {
                                    if (i == 3) throw std::runtime_error("item 3");
                                  }),
               std::runtime_error);
}

}  // namespace
}  // namespace nudge::detail
