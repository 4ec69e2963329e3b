#pragma once
// Threads that persist between calls, for real-time work split into items
// (IkStreams: one avatar an item, a frame a call). A frame cannot pay for
// starting threads (tens of microseconds each, and a tail of hundreds when
// the machine is busy), so the workers wait on a condition variable between
// calls. The calling thread works too; items are taken in order from a
// shared counter, so a slow item does not hold up the others' thread.
#include <atomic>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

class WorkerPool {
 public:
  // `threads` in all, the caller's included (1: no workers, all on the caller).
  explicit WorkerPool(unsigned threads) {
    for (unsigned t = 1; t < threads; ++t) workers_.emplace_back([this] { work(); });
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    start_.notify_all();
    for (std::thread& t : workers_) t.join();
  }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  unsigned threads() const { return static_cast<unsigned>(workers_.size()) + 1; }

  // fn(ctx, i) for every i in [0, n), on the workers and the caller; returns
  // when every item is done. The first exception an item throws is
  // rethrown here (the other items still run). Not reentrant: one run at a
  // time per pool.
  void run(Index n, void (*fn)(void*, Index), void* ctx) {
    if (n <= 0) return;
    if (workers_.empty() || n == 1) {
      for (Index i = 0; i < n; ++i) fn(ctx, i);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      fn_ = fn;
      ctx_ = ctx;
      n_ = n;
      next_.store(0, std::memory_order_relaxed);
      busy_ = static_cast<unsigned>(workers_.size());
      error_ = nullptr;
      ++generation_;
    }
    start_.notify_all();
    take();
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return busy_ == 0; });
    if (error_) std::rethrow_exception(error_);
  }

 private:
  // Items from the shared counter until none is left.
  void take() {
    for (Index i = next_.fetch_add(1, std::memory_order_relaxed); i < n_; i = next_.fetch_add(1, std::memory_order_relaxed)) {
      try {
        fn_(ctx_, i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
      }
    }
  }

  void work() {
    unsigned long seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        start_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      take();
      std::lock_guard<std::mutex> lock(mutex_);
      if (--busy_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  bool stop_ = false;
  unsigned long generation_ = 0;
  unsigned busy_ = 0;
  void (*fn_)(void*, Index) = nullptr;
  void* ctx_ = nullptr;
  Index n_ = 0;
  std::atomic<Index> next_{0};
  std::exception_ptr error_;
};

}  // namespace gplvm_ik::detail
