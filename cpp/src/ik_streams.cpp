// Paths: a stream's frames one at a time (IkStream), a path as a stream
// (solve_trajectory), several paths on threads (solve_trajectories), and
// several avatars' streams stepped together on threads that persist
// between frames (IkStreams).
#include <algorithm>
#include <atomic>
#include <exception>
#include <sstream>
#include <thread>

#include "detail/validate.hpp"
#include "detail/worker_pool.hpp"
#include "gplvm_ik/ik.hpp"

namespace gplvm_ik {

namespace {

// The thread count asked for, or the hardware's for 0 (at least 1).
unsigned thread_count(unsigned threads) {
  if (threads > 0) return threads;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : hw;
}

}  // namespace

TrajectoryResult IkSolver::solve_trajectory(const MatrixRef& targets, const VectorRef& weights, const VectorRef& x0,
                                            const VectorRef& y0, IkWorkspace& ws, const MatrixRef& orientations,
                                            const VectorRef& orientation_weights) const {
  IkStream stream(*this, x0, y0, &ws);  // the same frames a stream gives
  return stream.steps(targets, weights, orientations, orientation_weights);
}

std::vector<TrajectoryResult> IkSolver::solve_trajectories(const std::vector<Matrix>& targets, const VectorRef& weights,
                                                           const VectorRef& x0, const VectorRef& y0,
                                                           unsigned threads, const std::vector<Matrix>& orientations,
                                                           const VectorRef& orientation_weights) const {
  if (!orientations.empty() && orientations.size() != targets.size())
    detail::fail("orientations must be empty or one matrix per trajectory (" + std::to_string(targets.size()) +
                 "); got " + std::to_string(orientations.size()));
  std::vector<TrajectoryResult> out(targets.size());
  threads = std::min<unsigned>(thread_count(threads), static_cast<unsigned>(std::max<size_t>(1, targets.size())));
  std::atomic<size_t> next{0};
  std::vector<std::exception_ptr> errors(threads);
  const Vector x0c = x0, y0c = y0, wc = weights, owc = orientation_weights;
  const Matrix none;
  auto work = [&](unsigned id) {
    try {
      IkWorkspace ws(*this);
      for (size_t i = next++; i < targets.size(); i = next++)
        out[i] = solve_trajectory(targets[i], wc, x0c, y0c, ws, orientations.empty() ? none : orientations[i], owc);
    } catch (...) {
      errors[id] = std::current_exception();
      next = targets.size();
    }
  };
  if (threads <= 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (unsigned i = 0; i < threads; ++i) pool.emplace_back(work, i);
    for (auto& t : pool) t.join();
  }
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  return out;
}

IkStream::IkStream(const IkSolver& solver) : IkStream(solver, solver.home_latent(), solver.predicted_pose(solver.home_latent())) {}

IkStream::IkStream(const IkSolver& solver, const VectorRef& x0, const VectorRef& y0)
    : IkStream(solver, x0, y0, nullptr) {}

IkStream::IkStream(const IkSolver& solver, const VectorRef& x0, const VectorRef& y0, IkWorkspace* ws)
    : solver_(&solver), own_(ws ? nullptr : std::make_unique<IkWorkspace>(solver)), ws_(ws ? ws : own_.get()) {
  reset(x0, y0);
}

void IkStream::reset(const VectorRef& x0, const VectorRef& y0) {
  const Index q = solver_->prior().latent_dim(), D = solver_->skeleton().feature_dim();
  if (x0.size() != q) detail::fail("x0 must have q = " + std::to_string(q) + " entries; got " + std::to_string(x0.size()));
  if (y0.size() != D) detail::fail("y0 must have D = " + std::to_string(D) + " entries; got " + std::to_string(y0.size()));
  detail::require_finite("x0", x0);
  detail::require_finite("y0", y0);
  x0_ = x0;
  y0_ = y0;
  reset();
}

void IkStream::reset() {
  x_ = x0_;
  y_ = y0_;
  recent_ = Matrix::Zero(std::max(solver_->dynamics_order(), 1), solver_->prior().latent_dim());
  frames_ = 0;
}

IkResult IkStream::step(const std::vector<IkGoal>& goals) {
  const int p = solver_->dynamics_order();
  prior_.weight = 0;
  if (p > 0 && frames_ >= p) solver_->dynamics_prior(recent_, prior_, scratch_);
  // After the first frame the previous answer also fixes a model's velocity columns.
  const bool couple = frames_ > 0 && solver_->options().velocity_from_previous;
  IkResult r = solver_->solve(goals, x_, y_, *ws_, prior_, couple ? &y_ : nullptr);
  for (Index i = recent_.rows() - 1; i > 0; --i) recent_.row(i) = recent_.row(i - 1);
  recent_.row(0) = r.x.transpose();
  x_ = r.x;  // temporal coherence: the next frame starts here
  y_ = r.y;
  ++frames_;
  return r;
}

TrajectoryResult IkStream::steps(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
                                 const VectorRef& orientation_weights) {
  const Index E = static_cast<Index>(solver_->effectors().size());
  check_path_goals(targets, weights, orientations, orientation_weights, E);
  const Index T = targets.rows(), q = solver_->prior().latent_dim(), D = solver_->skeleton().feature_dim();
  TrajectoryResult out(T, q, D);
  std::vector<IkGoal> goals(static_cast<size_t>(E));
  for (Index t = 0; t < T; ++t) {
    frame_goals(targets, t, weights, orientations, orientation_weights, goals);
    out.set(t, step(goals));
  }
  return out;
}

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
