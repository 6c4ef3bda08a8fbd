#pragma once
// A minimal, explicit parallel-for on std::thread for the geometry layer (STYLE.md §8): the number
// of threads is an argument, work is split into fixed contiguous chunks, and nothing process-global
// is touched. Callers keep results reproducible by writing per-item or per-chunk outputs and
// reducing them in a fixed order afterwards.

#include <algorithm>
#include <atomic>
#include <barrier>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace nudge::detail {

/// The thread count to use: `requested` if positive, else the hardware concurrency (at least 1).
inline int resolveThreads(int requested) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

/// Runs body(t) for t in [0, threads) on `threads` threads, the caller being thread 0, and
/// rethrows the first exception (by thread index) after all joined. threads >= 2.
template <typename Body>
void runOnThreads(int threads, Body&& body) {
  std::vector<std::exception_ptr> errors(threads);
  auto worker = [&](int t) {
    try {
      body(t);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker, t);
  worker(0);
  for (auto& th : pool) th.join();
  for (auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

/// Calls fn(begin, end, chunk) on `num_chunks` contiguous chunks of [0, n), chunk c covering
/// [c*n/num_chunks, (c+1)*n/num_chunks). Runs on min(threads, chunks) threads including the
/// caller; chunk boundaries depend only on n and num_chunks, never on timing. The first exception
/// thrown by fn is rethrown on the calling thread after all threads joined.
template <typename Fn>
void parallelChunks(int n, int num_chunks, int num_threads, Fn&& fn) {
  if (n <= 0) return;
  num_chunks = std::clamp(num_chunks, 1, n);
  const int threads = std::min(resolveThreads(num_threads), num_chunks);
  auto chunk_begin = [&](int c) {
    return static_cast<int>(static_cast<long long>(n) * c / num_chunks);
  };
  if (threads == 1) {
    for (int c = 0; c < num_chunks; ++c) fn(chunk_begin(c), chunk_begin(c + 1), c);
    return;
  }
  runOnThreads(threads, [&](int t) {
    // Static round-robin assignment of chunks to threads: deterministic and cheap.
    for (int c = t; c < num_chunks; c += threads) fn(chunk_begin(c), chunk_begin(c + 1), c);
  });
}

/// parallelChunks with one chunk per thread and a minimum amount of work per thread:
/// below `min_items_per_thread` items per thread fewer threads are used, since starting a thread
/// costs ~20-50 us. fn(begin, end, chunk).
template <typename Fn>
void parallelFor(int n, int num_threads, int min_items_per_thread, Fn&& fn) {
  if (n <= 0) return;
  const int by_work = std::max(1, n / std::max(1, min_items_per_thread));
  const int threads = std::min(resolveThreads(num_threads), by_work);
  parallelChunks(n, threads, threads, std::forward<Fn>(fn));
}

/// Calls fn(i) for every i in [0, n) on min(threads, n) threads including the caller, each
/// thread taking the next item not yet taken: for a few items of very unequal cost, where fixed
/// chunks would leave a thread idle. Which thread runs an item depends on timing, so fn must
/// write per-item outputs only. The first exception is rethrown after all threads joined.
template <typename Fn>
void parallelForDynamic(int n, int num_threads, Fn&& fn) {
  if (n <= 0) return;
  const int threads = std::min(resolveThreads(num_threads), n);
  if (threads == 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  runOnThreads(threads, [&](int) {
    try {
      for (int i = next++; i < n && !failed; i = next++) fn(i);
    } catch (...) {
      failed = true;  // the other threads take no further items
      throw;
    }
  });
}

/// Rounds of parallel work on one team of threads started once (the caller included), for loops
/// whose rounds are too short to start threads for each: every round, each thread t of
/// `num_threads` calls work(t, num_threads); once all are done, one thread calls next(), which
/// prepares the following round and returns false to stop (std::barrier's completion step, so
/// no thread sees a half-prepared round). The caller prepares round 0 before the call. An
/// exception from work or next stops the rounds and is rethrown on the calling thread.
template <typename Work, typename Next>
void teamRounds(int num_threads, Work&& work, Next&& next) {
  num_threads = std::max(1, num_threads);
  if (num_threads == 1) {
    do {
      work(0, 1);
    } while (next());
    return;
  }
  std::atomic<bool> failed{false};
  bool stop = false;  // written only in the completion step, read after the barrier
  std::exception_ptr error;
  std::mutex error_mutex;
  auto keep = [&](std::exception_ptr e) {
    const std::lock_guard<std::mutex> lock(error_mutex);
    if (!error) error = e;
    failed = true;
  };
  auto completion = [&]() noexcept {
    if (failed) {
      stop = true;
      return;
    }
    try {
      stop = !next();
    } catch (...) {
      keep(std::current_exception());
      stop = true;
    }
  };
  std::barrier sync(num_threads, completion);
  auto body = [&](int t) {
    while (true) {
      try {
        work(t, num_threads);
      } catch (...) {
        keep(std::current_exception());
      }
      sync.arrive_and_wait();
      if (stop) break;
    }
  };
  std::vector<std::thread> team;
  team.reserve(num_threads - 1);
  for (int t = 1; t < num_threads; ++t) team.emplace_back(body, t);
  body(0);
  for (auto& th : team) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace nudge::detail
