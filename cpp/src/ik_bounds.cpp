// The search's bounds: on z = [x, u] (the latent cloud and each varying
// pose entry's training range, widened), the bounds from the data
// (IkOptions::root, joint_limits) on the root's entries and the other
// joints' quaternions, and each frame's (a Fixed root at its start pose).
#include <vector>

#include "detail/ik_workspace.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

void IkSolver::make_bounds() {
  const PosePrior& prior = *prior_;
  const Matrix& Y = prior.training_poses();
  const Vector& mean = prior.pose_mean();
  const Vector& scale = prior.pose_scale();
  const Skeleton& skeleton = *skeleton_;
  // Bounds on z = [x, ya]: the latent cloud and the pose range, widened.
  const Index q = prior_->latent_dim(), da = prior_->active_dim();
  lower_.resize(q + da);
  upper_.resize(q + da);
  for (Index c = 0; c < q; ++c) {
    const Matrix& X = prior.training_latent();
    const double lo = X.col(c).minCoeff(), hi = X.col(c).maxCoeff(), pad = 0.5 * (hi - lo) + 1.0;
    lower_[c] = (lo - pad) * prior.latent_scales()[c];
    upper_[c] = (hi + pad) * prior.latent_scales()[c];
  }
  for (Index k = 0; k < da; ++k) {
    const Index col = prior_->active()[static_cast<size_t>(k)];
    const double lo = Y.col(col).minCoeff(), hi = Y.col(col).maxCoeff(), pad = hi - lo;
    const double wk = scale[col], mu = mean[col];
    lower_[q + k] = (lo - pad - mu) * wk;
    upper_[q + k] = (hi + pad - mu) * wk;
  }
  // The bounds from the data (IkOptions::root, joint_limits): the root's
  // entries (its translation and quaternion columns) and the other rotated
  // joints' quaternion columns.
  const Index D = skeleton.feature_dim();
  // Per column: 0 not bounded, 1 a root translation, 2 a root rotation, 3 a joint's rotation.
  std::vector<int> kind(static_cast<size_t>(D), 0);
  for (Index j = 0; j < skeleton.num_joints(); ++j) {
    const bool root = skeleton.parents()[static_cast<size_t>(j)] == -1;
    if (root && skeleton.translation_slot(j) >= 0)
      for (Index c = 0; c < 3; ++c) kind[static_cast<size_t>(skeleton.translation_slot(j) + c)] = 1;
    if (skeleton.rotation_slot(j) >= 0)
      for (Index c = 0; c < 4; ++c) kind[static_cast<size_t>(skeleton.rotation_slot(j) + c)] = root ? 2 : 3;
  }
  std::vector<Index> active_of(static_cast<size_t>(D), -1);
  for (Index k = 0; k < da; ++k) active_of[static_cast<size_t>(prior_->active()[static_cast<size_t>(k)])] = k;
  const bool root_boxed = options_.root != RootMode::Free;
  for (Index col = 0; col < D; ++col) {
    const int c = kind[static_cast<size_t>(col)];
    const Index k = active_of[static_cast<size_t>(col)];
    if (c == 0) continue;
    const bool boxed = c == 3 ? options_.joint_limits : root_boxed;
    if (c != 3 && k >= 0) root_active_.push_back(k);
    if (!boxed) continue;
    boxed_columns_.emplace_back(col, k);
    if (k < 0 || (c != 3 && options_.root != RootMode::Bounded)) continue;  // constant, or set per frame (Fixed)
    // The training range widened by the margin of itself (and root_pad on
    // the root's translation), tighter than the search's own bounds.
    const double lo = Y.col(col).minCoeff(), hi = Y.col(col).maxCoeff();
    const double pad = c == 3 ? options_.limit_margin * (hi - lo)
                              : options_.root_margin * (hi - lo) + (c == 1 ? options_.root_pad : 0.0);
    const double wk = scale[col], mu = mean[col];
    lower_[q + k] = (lo - pad - mu) * wk;
    upper_[q + k] = (hi + pad - mu) * wk;
  }
  // The same bounds on the varying pose entries, in pose units.
  pose_lower_.resize(da);
  pose_upper_.resize(da);
  for (Index k = 0; k < da; ++k) {
    const Index col = prior_->active()[static_cast<size_t>(k)];
    pose_lower_[k] = mean[col] + lower_[q + k] / scale[col];
    pose_upper_[k] = mean[col] + upper_[q + k] / scale[col];
  }
}

void IkSolver::frame_bounds(const VectorRef& y0, IkWorkspace::Impl& w) const {
  if (boxed_columns_.empty()) return;
  if (w.lower.size() != lower_.size() || w.reach_lower.size() != skeleton_->feature_dim())
    detail::fail("the workspace belongs to another solver");
  if (y0.size() != skeleton_->feature_dim())
    detail::fail("y0 must have D = " + std::to_string(skeleton_->feature_dim()) + " entries; got " +
                 std::to_string(y0.size()));
  const Index q = prior_->latent_dim();
  if (options_.root == RootMode::Fixed)
    for (const Index k : root_active_) {
      const Index col = prior_->active()[static_cast<size_t>(k)];
      w.pose_lower[k] = w.pose_upper[k] = y0[col];
      w.lower[q + k] = w.upper[q + k] = (y0[col] - prior_->pose_mean()[col]) * prior_->pose_scale()[col];
    }
  // A reach keeps to the same box (a constant entry at its value).
  for (const auto& [col, k] : boxed_columns_) {
    w.reach_lower[col] = k < 0 ? y_fixed_[col] : w.pose_lower[k];
    w.reach_upper[col] = k < 0 ? y_fixed_[col] : w.pose_upper[k];
  }
}

}  // namespace gplvm_ik
