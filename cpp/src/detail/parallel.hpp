#pragma once
// Splitting a large loop over the machine's cores: std::thread, no pool.
// For training-time passes over N x M arrays (sparse models), where a
// thread's start (tens of microseconds) is small against the work; the
// real-time IK paths never use it.
#include <algorithm>
#include <array>
#include <thread>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

inline constexpr int kMaxLoopThreads = 8;

// Threads for a loop of `work` multiply-adds: 1 below about a million.
inline int loop_threads(double work) {
  if (work < 1e6) return 1;
  const unsigned hw = std::thread::hardware_concurrency();
  return std::clamp(static_cast<int>(hw == 0 ? 1 : hw), 1, kMaxLoopThreads);
}

// f(part, begin, end) over `threads` contiguous parts of [0, n), part 0 on
// the calling thread. Exceptions must not escape f.
template <class F>
void parallel_parts(Index n, int threads, F&& f) {
  threads = std::max(1, std::min<int>(threads, static_cast<int>(std::max<Index>(n, 1))));
  if (threads == 1) {
    f(0, Index{0}, n);
    return;
  }
  std::array<std::thread, kMaxLoopThreads> pool;
  const Index step = (n + threads - 1) / threads;
  for (int t = 1; t < threads; ++t) {
    const Index b = std::min(n, t * step), e = std::min(n, (t + 1) * step);
    pool[static_cast<size_t>(t)] = std::thread([&f, t, b, e] { f(t, b, e); });
  }
  f(0, Index{0}, std::min(n, step));
  for (int t = 1; t < threads; ++t) pool[static_cast<size_t>(t)].join();
}

}  // namespace gplvm_ik::detail
