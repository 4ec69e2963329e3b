// C++ timings of one L_GP value + gradient (no Python in the loop).
#include <benchmark/benchmark.h>

#include <random>

#include "gplvm_ik/scaled_gplvm.hpp"

namespace {

void BM_SgplvmValueAndGradient(benchmark::State& state) {
  const gplvm_ik::Index n = state.range(0), d = 40;
  std::mt19937_64 rng(0);
  std::normal_distribution<double> nd;
  gplvm_ik::Matrix Y(n, d), X(n, 2);
  for (gplvm_ik::Index i = 0; i < Y.size(); ++i) Y.data()[i] = nd(rng);
  for (gplvm_ik::Index i = 0; i < X.size(); ++i) X.data()[i] = nd(rng);
  gplvm_ik::SgplvmObjective objective(Y, 2);
  gplvm_ik::SgplvmGradient grad;
  const gplvm_ik::Vector w = gplvm_ik::Vector::Ones(d);
  for (auto _ : state) benchmark::DoNotOptimize(objective.value_and_gradient(X, {1.0, 100.0, 1.0}, w, grad));
  state.counters["GFLOP/s"] = benchmark::Counter(static_cast<double>(n * n * n + 3 * n * n * d) * 1e-9,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_SgplvmValueAndGradient)->Arg(100)->Arg(250)->Arg(500)->Arg(1000)->Unit(benchmark::kMillisecond);

}  // namespace
