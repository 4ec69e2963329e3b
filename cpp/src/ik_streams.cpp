// A frame's goals from a path's arrays, and several avatars' streams
// stepped together on threads that persist between frames.
#include <sstream>
#include <thread>

#include "detail/validate.hpp"
#include "detail/worker_pool.hpp"
#include "gplvm_ik/ik.hpp"

namespace gplvm_ik {

void check_path_goals(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
                      const VectorRef& orientation_weights, Index E) {
  if (targets.cols() != 3 * E) {
    std::ostringstream s;
    s << "targets must be [T, 3 E] = [T, " << 3 * E << "] for " << E << " effector(s); got " << detail::shape_of(targets);
    detail::fail(s.str());
  }
  if (weights.size() != E) detail::fail("weights must have one entry per effector");
  detail::check_position_goals(targets, E);
  if (orientations.size() > 0) {
    detail::check_orientation_goals(orientations, targets.rows(), E);
    if (orientation_weights.size() != E) detail::fail("orientation_weights must have one entry per effector");
  }
}

void frame_goals(const MatrixRef& targets, Index t, const VectorRef& weights, const MatrixRef& orientations,
                 const VectorRef& orientation_weights, std::vector<IkGoal>& goals) {
  const Index E = weights.size();
  goals.resize(static_cast<size_t>(E));
  const bool oriented = orientations.size() > 0;
  for (Index e = 0; e < E; ++e) {
    IkGoal& g = goals[static_cast<size_t>(e)];
    g.target = targets.row(t).segment<3>(3 * e).transpose();
    g.has_position = !g.target.array().isNaN().all();
    g.weight = weights[e];
    g.has_orientation = oriented && !orientations.row(t).segment<4>(4 * e).array().isNaN().all();
    g.orientation = Eigen::Quaterniond::Identity();
    g.orientation_weight = 0.0;
    if (g.has_orientation) {
      const auto o = orientations.row(t).segment<4>(4 * e);
      g.orientation = Eigen::Quaterniond(o[0], o[1], o[2], o[3]);
      g.orientation_weight = orientation_weights[e];
    }
  }
}

namespace {

unsigned thread_count(unsigned threads) {
  if (threads > 0) return threads;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : hw;
}

}  // namespace

IkStreams::IkStreams(const IkSolver& solver, Index K, unsigned threads)
    : IkStreams(solver, K, solver.home_latent(), solver.predicted_pose(solver.home_latent()), threads) {}

IkStreams::IkStreams(const IkSolver& solver, Index K, const VectorRef& x0, const VectorRef& y0, unsigned threads)
    : solver_(&solver) {
  if (K < 1) detail::fail("streams need K >= 1 avatars; got " + std::to_string(K));
  for (Index k = 0; k < K; ++k) streams_.push_back(std::make_unique<IkStream>(solver, x0, y0));
  goals_.assign(static_cast<size_t>(K), std::vector<IkGoal>(solver.effectors().size()));
  set_threads(threads);
}

IkStreams::~IkStreams() = default;

unsigned IkStreams::threads() const { return pool_->threads(); }

void IkStreams::set_threads(unsigned threads) {
  const unsigned n = thread_count(threads);
  if (pool_ && pool_->threads() == n) return;
  pool_.reset();  // its workers end before the new ones start
  pool_ = std::make_unique<detail::WorkerPool>(n);
}

void IkStreams::step(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
                     const VectorRef& orientation_weights, std::vector<IkResult>& results) {
  const Index E = static_cast<Index>(solver_->effectors().size()), K = size();
  if (targets.rows() != K) {
    std::ostringstream s;
    s << "targets must have one row per avatar, [K, 3 E] = [" << K << ", " << 3 * E << "]; got "
      << detail::shape_of(targets);
    detail::fail(s.str());
  }
  check_path_goals(targets, weights, orientations, orientation_weights, E);
  results.resize(static_cast<size_t>(K));
  for (Index k = 0; k < K; ++k)
    frame_goals(targets, k, weights, orientations, orientation_weights, goals_[static_cast<size_t>(k)]);
  struct Frame {
    IkStreams* self;
    std::vector<IkResult>* results;
  } frame{this, &results};
  pool_->run(
      K,
      [](void* ctx, Index k) {
        Frame& f = *static_cast<Frame*>(ctx);
        (*f.results)[static_cast<size_t>(k)] = (*f.self)[k].step(f.self->goals_[static_cast<size_t>(k)]);
      },
      &frame);
}

void IkStreams::reset() {
  for (auto& s : streams_) s->reset();
}

}  // namespace gplvm_ik
