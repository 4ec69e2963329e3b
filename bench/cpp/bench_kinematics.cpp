// C++ timings of the kinematics hot path: one effector position plus its
// analytic Jacobian (what each IK objective/constraint evaluation needs),
// on a skeleton file written by bench/bench_kinematics.py (the synthetic
// catch character: 17 joints, the hand chain 5 of them, D = 27).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <random>

#include "gplvm_ik/skeleton.hpp"

namespace {

const gplvm_ik::Skeleton& skeleton() {
  static const gplvm_ik::Skeleton s = [] {
    const char* path = std::getenv("GPLVM_IK_BENCH_SKELETON");
    if (!path) {
      std::fprintf(stderr, "set GPLVM_IK_BENCH_SKELETON to a skeleton file (bench/bench_kinematics.py writes one)\n");
      std::exit(2);
    }
    return gplvm_ik::Skeleton::load(path);
  }();
  return s;
}

gplvm_ik::Vector random_pose(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n;
  gplvm_ik::Vector y(skeleton().feature_dim());
  for (gplvm_ik::Index i = 0; i < y.size(); ++i) y[i] = n(rng);
  return y;
}

void BM_EffectorPositionAndJacobian(benchmark::State& state) {
  const auto& s = skeleton();
  gplvm_ik::SkeletonWorkspace ws(s);
  gplvm_ik::Matrix J(3, s.feature_dim());
  const gplvm_ik::Vector y = random_pose(1);
  const gplvm_ik::Index e = s.effector_index("right_hand");
  for (auto _ : state) {
    const Eigen::Vector3d p = s.effector_jacobian(y, e, ws, J);
    benchmark::DoNotOptimize(p.data());
    benchmark::DoNotOptimize(J.data());
  }
}
BENCHMARK(BM_EffectorPositionAndJacobian);

void BM_EffectorPosition(benchmark::State& state) {
  const auto& s = skeleton();
  gplvm_ik::SkeletonWorkspace ws(s);
  const gplvm_ik::Vector y = random_pose(2);
  const gplvm_ik::Index e = s.effector_index("right_hand");
  for (auto _ : state) {
    const Eigen::Vector3d p = s.effector_position(y, e, ws);
    benchmark::DoNotOptimize(p.data());
  }
}
BENCHMARK(BM_EffectorPosition);

void BM_ForwardAllJoints(benchmark::State& state) {
  const auto& s = skeleton();
  gplvm_ik::SkeletonWorkspace ws(s);
  const gplvm_ik::Vector y = random_pose(3);
  for (auto _ : state) {
    s.forward(y, ws);
    benchmark::DoNotOptimize(ws.position.data());
  }
}
BENCHMARK(BM_ForwardAllJoints);

}  // namespace
