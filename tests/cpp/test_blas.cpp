// The process-wide BLAS thread guard (blas.hpp, detail/blas_threads.hpp):
// one reference count for every serial section, nested or concurrent, on
// any thread; the first in saves the count, the last out restores it.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>
#include <random>
#include <thread>
#include <vector>

#include "detail/blas_threads.hpp"
#include "gplvm_ik/blas.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

// Puts the process at two BLAS threads for a test and back afterwards;
// skips without OpenBLAS (the guard then does nothing by design).
class BlasThreads : public ::testing::Test {
 protected:
  void SetUp() override {
    before_ = blas_threads();
    if (before_ == 0) GTEST_SKIP() << "not linked against OpenBLAS: its thread count cannot be set";
    set_blas_threads(2);
    if (blas_threads() != 2) GTEST_SKIP() << "OpenBLAS refuses a second thread here";
    ASSERT_EQ(detail::serial_blas_users(), 0);
  }
  void TearDown() override {
    if (before_ > 0) set_blas_threads(before_);
  }
  int before_ = 0;
};

TEST_F(BlasThreads, NestedGuardsOfBothKindsShareOneCount) {
  {
    const SerialBlas outer;
    EXPECT_EQ(blas_threads(), 1);
    {
      const detail::SmallProblemBlasThreads small(10, detail::kSerialMax);
      EXPECT_EQ(detail::serial_blas_users(), 2);
      const SerialBlas inner;
      EXPECT_EQ(detail::serial_blas_users(), 3);
      EXPECT_EQ(blas_threads(), 1);
    }
    EXPECT_EQ(detail::serial_blas_users(), 1);
    EXPECT_EQ(blas_threads(), 1);  // the inner guards restored nothing
  }
  EXPECT_EQ(detail::serial_blas_users(), 0);
  EXPECT_EQ(blas_threads(), 2);
  // A problem above the size threshold keeps the threads and joins nothing.
  const detail::SmallProblemBlasThreads big(1000, detail::kSerialMax);
  EXPECT_EQ(detail::serial_blas_users(), 0);
  EXPECT_EQ(blas_threads(), 2);
}

TEST_F(BlasThreads, TheLastGuardOutRestoresWhateverTheOrder) {
  // Two guards that end in the order they began (as on two threads): the
  // first one's end must not restore the count while the second still runs.
  std::optional<SerialBlas> first, second;
  first.emplace();
  second.emplace();
  first.reset();
  EXPECT_EQ(blas_threads(), 1);
  EXPECT_EQ(detail::serial_blas_users(), 1);
  second.reset();
  EXPECT_EQ(blas_threads(), 2);
  EXPECT_EQ(detail::serial_blas_users(), 0);
}

TEST_F(BlasThreads, ACountSetDuringASerialSectionIsWhatTheLastOneOutRestores) {
  {
    const SerialBlas guard;
    EXPECT_TRUE(set_blas_threads(1));
    EXPECT_EQ(blas_threads(), 1);
    EXPECT_TRUE(set_blas_threads(2));
    EXPECT_EQ(blas_threads(), 1);  // still serial inside
    EXPECT_TRUE(set_blas_threads(1));
  }
  EXPECT_EQ(blas_threads(), 1);  // the value set last, not the one saved on entry
  EXPECT_TRUE(set_blas_threads(2));
  EXPECT_EQ(blas_threads(), 2);
}

TEST_F(BlasThreads, ConcurrentGuardsAndObjectivesKeepOneThreadUntilAllHaveLeft) {
  // Threads entering and leaving guards of both kinds, nested, at seeded
  // random moments, beside threads evaluating a small L_GP (whose own
  // guards join the count). Inside any guard the process has one thread;
  // when all are done the count is back to two and no guard is left.
  std::atomic<int> wrong{0};
  std::atomic<bool> go{false};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      std::mt19937_64 rng(static_cast<std::uint64_t>(17 + t));
      std::uniform_int_distribution<int> pause(0, 50);
      while (!go) std::this_thread::yield();
      for (int i = 0; i < 300; ++i) {
        std::optional<SerialBlas> outer;
        std::optional<detail::SmallProblemBlasThreads> small;
        if ((i + t) % 2) outer.emplace();
        else small.emplace(20, detail::kSerialMax);
        if (blas_threads() != 1) ++wrong;
        std::this_thread::sleep_for(std::chrono::microseconds(pause(rng)));
        {
          const SerialBlas inner;
          if (blas_threads() != 1) ++wrong;
        }
        if (blas_threads() != 1) ++wrong;
      }
    });
  for (int t = 0; t < 2; ++t)
    threads.emplace_back([&, t] {
      std::mt19937_64 rng(static_cast<std::uint64_t>(5 + t));
      const Matrix Y = test::random_matrix(40, 5, rng), X = test::random_matrix(40, 2, rng);
      const Vector w = Vector::Ones(5);
      SgplvmObjective objective(Y, 2);
      while (!go) std::this_thread::yield();
      for (int i = 0; i < 200; ++i) {
        const double v = objective.value(X, {1.0, 100.0, 1.0}, w);
        if (!std::isfinite(v)) ++wrong;
      }
    });
  go = true;
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(wrong.load(), 0);
  EXPECT_EQ(detail::serial_blas_users(), 0);
  EXPECT_EQ(blas_threads(), 2);
}

}  // namespace
