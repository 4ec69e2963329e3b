// Learning a hierarchical GP-LVM (hierarchical.hpp): the objective over
// theta with its analytic gradient, one SgplvmObjective per part and one for
// the root, minimised by an optimiser of optimizers.hpp.
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "detail/training_run.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/hierarchical.hpp"

namespace gplvm_ik {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

void validate_hierarchical_fit_options(const HierarchicalFitOptions& o) {
  if (o.root_latent_dim < 1) detail::fail("root_latent_dim must be >= 1; got " + std::to_string(o.root_latent_dim));
  if (o.parts.empty()) detail::fail("parts must name at least one part (name, columns)");
  if (!o.part_latent_dims.empty() && o.part_latent_dims.size() != o.parts.size()) {
    std::ostringstream s;
    s << "part_latent_dims must be empty (2 each) or have one entry per part (" << o.parts.size() << "); got "
      << o.part_latent_dims.size();
    detail::fail(s.str());
  }
  for (size_t i = 0; i < o.part_latent_dims.size(); ++i)
    if (o.part_latent_dims[i] < 1)
      detail::fail("part_latent_dims: part '" + o.parts[i].first + "' has q = " + std::to_string(o.part_latent_dims[i]) +
                   "; it must be >= 1");
  validate_minimize_options(o.minimize);
  validate_kernel_params(o.initial_kernel);
  detail::require_positive("root_alpha", o.root_alpha);
  detail::require_positive("root_beta", o.root_beta);
  if (o.inducing < 0) detail::fail("inducing must be >= 0 (0: the exact model); got " + std::to_string(o.inducing));
  if (o.approximation == Approximation::Exact)
    detail::fail("approximation must be one of 'vfe', 'dtc', 'fitc'; got 'exact'");
  validate_inducing_init(o.inducing_init);
}

namespace {

Matrix checked_data(const MatrixRef& Y, const HierarchicalFitOptions& o) {
  validate_hierarchical_fit_options(o);
  if (Y.cols() < 1) detail::fail("Y must be [N, D] with D >= 1; got " + detail::shape_of(Y));
  Index q_max = o.root_latent_dim;
  for (Index q : o.part_latent_dims) q_max = std::max(q_max, q);
  if (o.part_latent_dims.empty()) q_max = std::max<Index>(q_max, 2);
  if (Y.rows() <= q_max) {
    std::ostringstream s;
    s << "Y must be [N, D] with N > every latent dimension (" << q_max << "); got " << detail::shape_of(Y);
    detail::fail(s.str());
  }
  detail::require_finite("Y", Y);
  validate_hierarchical_parts(o.parts, Y.cols());
  if (o.inducing > Y.rows()) {
    std::ostringstream s;
    s << "inducing = " << o.inducing << " is more than the N = " << Y.rows() << " training frames";
    detail::fail(s.str());
  }
  return Y;
}

Matrix columns_of(const MatrixRef& Y, const std::vector<Index>& columns) {
  Matrix out(Y.rows(), static_cast<Index>(columns.size()));
  for (size_t k = 0; k < columns.size(); ++k) out.col(static_cast<Index>(k)) = Y.col(columns[k]);
  return out;
}

}  // namespace

HierarchicalObjective::Part::Part(std::string name_, std::vector<Index> columns_, std::vector<Index> active_,
                                  Index q_, Index offset_, Index leaf_col_, const MatrixRef& Ya, Index inducing,
                                  Approximation approximation)
    : name(std::move(name_)),
      columns(std::move(columns_)),
      active(std::move(active_)),
      q(q_),
      offset(offset_),
      leaf_col(leaf_col_),
      w(Ya.cols()) {
  if (inducing > 0) sparse.emplace(Ya, q_, inducing, approximation);
  else dense.emplace(Ya, q_);
}

HierarchicalObjective::HierarchicalObjective(const MatrixRef& Y, const HierarchicalFitOptions& options)
    : Y_(checked_data(Y, options)), options_(options), sequences_(options.sequences) {
  n_ = Y_.rows();
  q0_ = options.root_latent_dim;
  if (sequences_.empty()) sequences_ = {{0, n_}};
  validate_sequences(sequences_, n_, 1);
  Index offset = n_ * q0_;
  for (size_t i = 0; i < options.parts.size(); ++i) {
    const auto& [name, columns] = options.parts[i];
    const Matrix Yi = columns_of(Y_, columns);
    const std::vector<Index> active = varying_columns(Yi);
    if (active.empty()) detail::fail("part '" + name + "' has no varying column: every one of its columns is constant");
    const Index q = options.part_latent_dims.empty() ? 2 : options.part_latent_dims[i];
    parts_.emplace_back(name, columns, active, q, offset, leaf_dim_, columns_of(Yi, active), options.inducing,
                        options.approximation);
    offset += n_ * q + 3 + static_cast<Index>(active.size());
    leaf_dim_ += q;
  }
  m_ = options.inducing;
  gamma0_at_ = offset;
  offset += 1;
  if (m_ > 0) {
    for (Part& p : parts_) {
      p.z_offset = offset;
      offset += m_ * p.q;
    }
    z0_offset_ = offset;
    offset += m_ * q0_;
  }
  theta0_.resize(offset);
  leaf_.resize(n_, leaf_dim_);
  g_leaf_.resize(n_, leaf_dim_);
  ones_ = Vector::Ones(leaf_dim_);
  const KernelParams& k0 = options.initial_kernel;
  for (Part& p : parts_) {
    const Matrix Yv = columns_of(columns_of(Y_, p.columns), p.active);
    const Matrix Ya = Yv.rowwise() - Yv.colwise().mean();
    const Matrix Xi = pca_latent(Ya, p.q, options.seed);
    if (m_ > 0) {
      const Matrix Z = initial_inducing(Xi, m_, options.inducing_init, options.seed);
      theta0_.segment(p.z_offset, m_ * p.q) = Eigen::Map<const Vector>(Z.data(), m_ * p.q);
    }
    leaf_.middleCols(p.leaf_col, p.q) = Xi;
    theta0_.segment(p.offset, n_ * p.q) = Eigen::Map<const Vector>(Xi.data(), n_ * p.q);
    const Index k = p.offset + n_ * p.q;
    theta0_.segment(k, 3) << std::log(k0.alpha), std::log(k0.beta), std::log(k0.gamma);
    const Eigen::ArrayXd var = Ya.array().square().colwise().mean().transpose();
    theta0_.segment(k + 3, p.w.size()) = -0.5 * var.log();  // log(1/std)
  }
  const Matrix X0 = pca_latent(leaf_, q0_, options.seed);
  theta0_.head(n_ * q0_) = Eigen::Map<const Vector>(X0.data(), n_ * q0_);
  theta0_[gamma0_at_] = std::log(k0.gamma);
  if (m_ > 0) {
    const Matrix Z0 = initial_inducing(X0, m_, options.inducing_init, options.seed);
    theta0_.segment(z0_offset_, m_ * q0_) = Eigen::Map<const Vector>(Z0.data(), m_ * q0_);
    sparse_root_.emplace(leaf_, q0_, m_, options.approximation);
  } else {
    root_.emplace(leaf_, q0_);
  }
}

void HierarchicalObjective::check_size(const Vector& t) const {
  if (t.size() != theta0_.size())
    detail::fail("theta must have " + std::to_string(theta0_.size()) + " entries; got " + std::to_string(t.size()));
}

Matrix HierarchicalObjective::root_latent(const Vector& t) const {
  check_size(t);
  return Eigen::Map<const Matrix>(t.data(), n_, q0_);
}

Matrix HierarchicalObjective::leaf_latent(const Vector& t) const {
  check_size(t);
  Matrix leaf(n_, leaf_dim_);
  for (const Part& p : parts_) leaf.middleCols(p.leaf_col, p.q) = Eigen::Map<const Matrix>(t.data() + p.offset, n_, p.q);
  return leaf;
}

double HierarchicalObjective::operator()(const Vector& t, Vector* g) {
  check_size(t);
  if (!t.allFinite()) return kInf;
  if (g) g->resize(t.size());
  double value = 0;
  for (Part& p : parts_) {
    const Eigen::Map<const Matrix> X(t.data() + p.offset, n_, p.q);
    const Index k = p.offset + n_ * p.q;
    const KernelParams kp{std::exp(t[k]), std::exp(t[k + 1]), std::exp(t[k + 2])};
    p.w = t.segment(k + 3, p.w.size()).array().exp();
    for (double v : {kp.alpha, kp.beta, kp.gamma})
      if (!(std::isfinite(v) && v > 0)) return kInf;
    if (!p.w.allFinite() || !(p.w.array() > 0).all()) return kInf;
    leaf_.middleCols(p.leaf_col, p.q) = X;
    // The part's own unit prior 1/2 |X_i|^2 is replaced by the root GP.
    const Eigen::Map<const Matrix> Z(t.data() + p.z_offset, m_, m_ > 0 ? p.q : 0);
    if (!g) {
      value += (p.sparse ? p.sparse->value(X, Z, kp, p.w) : p.dense->value(X, kp, p.w)) - 0.5 * X.squaredNorm();
      continue;
    }
    if (p.sparse) {
      value += p.sparse->value_and_gradient(X, Z, kp, p.w, p.sparse_grad);
      p.grad = p.sparse_grad.base;
      g->segment(p.z_offset, m_ * p.q) = Eigen::Map<const Vector>(p.sparse_grad.Z.data(), m_ * p.q);
    } else {
      value += p.dense->value_and_gradient(X, kp, p.w, p.grad);
    }
    value -= 0.5 * X.squaredNorm();
    g_leaf_.middleCols(p.leaf_col, p.q) = p.grad.X - X;
    (*g)[k] = p.grad.alpha * kp.alpha;  // d/dlog t = t d/dt
    (*g)[k + 1] = p.grad.beta * kp.beta;
    (*g)[k + 2] = p.grad.gamma * kp.gamma;
    g->segment(k + 3, p.w.size()) = p.grad.w.array() * p.w.array();
  }
  const Index last = gamma0_at_;
  const KernelParams root_kernel{options_.root_alpha, options_.root_beta, std::exp(t[last])};
  if (!(std::isfinite(root_kernel.gamma) && root_kernel.gamma > 0)) return kInf;
  const Eigen::Map<const Matrix> X0(t.data(), n_, q0_);
  const Eigen::Map<const Matrix> Z0(t.data() + z0_offset_, m_, m_ > 0 ? q0_ : 0);
  if (sparse_root_) {
    sparse_root_->set_data(leaf_);
    if (!g) return value + sparse_root_->value(X0, Z0, root_kernel, ones_);
    value += sparse_root_->value_and_gradient(X0, Z0, root_kernel, ones_, root_sparse_grad_);
    root_grad_ = root_sparse_grad_.base;
    g->segment(z0_offset_, m_ * q0_) = Eigen::Map<const Vector>(root_sparse_grad_.Z.data(), m_ * q0_);
  } else {
    root_->set_data(leaf_);
    if (!g) return value + root_->value(X0, root_kernel, ones_);
    value += root_->value_and_gradient(X0, root_kernel, ones_, root_grad_);
  }
  // The root's data are the leaf latents, centred: with G = dL/dXc =
  // K_0^-1 Xc (sparse: C_0^-1 Xc; w = 1), dL/dX_leaf = G - 1 (1^T G) / N.
  const Matrix& G = sparse_root_ ? sparse_root_->solved_data() : root_->solved_data();
  g_leaf_ += G;
  g_leaf_.rowwise() -= G.colwise().mean();
  g->head(n_ * q0_) = Eigen::Map<const Vector>(root_grad_.X.data(), n_ * q0_);
  for (const Part& p : parts_) {
    const Matrix gX = g_leaf_.middleCols(p.leaf_col, p.q);
    g->segment(p.offset, n_ * p.q) = Eigen::Map<const Vector>(gX.data(), n_ * p.q);
  }
  (*g)[last] = root_grad_.gamma * root_kernel.gamma;
  return value;
}

HierarchicalGplvm HierarchicalObjective::model(const Vector& t) {
  check_size(t);
  std::vector<HierarchicalPart> parts;
  for (Part& p : parts_) {
    const Matrix X = Eigen::Map<const Matrix>(t.data() + p.offset, n_, p.q);
    const Index k = p.offset + n_ * p.q;
    const KernelParams kp{std::exp(t[k]), std::exp(t[k + 1]), std::exp(t[k + 2])};
    p.w = t.segment(k + 3, p.w.size()).array().exp();
    leaf_.middleCols(p.leaf_col, p.q) = X;
    Vector w_full = Vector::Ones(static_cast<Index>(p.columns.size()));  // constant columns keep w = 1 (unused)
    for (size_t a = 0; a < p.active.size(); ++a) w_full[p.active[a]] = p.w[static_cast<Index>(a)];
    const Matrix Yi = columns_of(Y_, p.columns);
    if (p.sparse) {
      const Matrix Z = Eigen::Map<const Matrix>(t.data() + p.z_offset, m_, p.q);
      p.sparse->value(X, Z, kp, p.w);  // find the jitter this point needs
      parts.push_back(HierarchicalPart{
          p.name, p.columns, ScaledGplvm(Yi, X, kp, w_full, p.sparse->last_jitter(), Z, options_.approximation)});
    } else {
      p.dense->value(X, kp, p.w);
      parts.push_back(HierarchicalPart{p.name, p.columns, ScaledGplvm(Yi, X, kp, w_full, p.dense->last_jitter())});
    }
  }
  const KernelParams root_kernel{options_.root_alpha, options_.root_beta, std::exp(t[gamma0_at_])};
  const Matrix X0 = Eigen::Map<const Matrix>(t.data(), n_, q0_);
  std::optional<ScaledGplvm> fitted_root;
  if (sparse_root_) {
    const Matrix Z0 = Eigen::Map<const Matrix>(t.data() + z0_offset_, m_, q0_);
    sparse_root_->set_data(leaf_);
    sparse_root_->value(X0, Z0, root_kernel, ones_);
    fitted_root.emplace(leaf_, X0, root_kernel, ones_, sparse_root_->last_jitter(), Z0, options_.approximation);
  } else {
    root_->set_data(leaf_);
    root_->value(X0, root_kernel, ones_);
    fitted_root.emplace(leaf_, X0, root_kernel, ones_, root_->last_jitter());
  }
  ScaledGplvm root = std::move(*fitted_root);
  root.set_sequences(sequences_);
  return HierarchicalGplvm(std::move(parts), std::move(root));
}

HierarchicalFitResult fit_hierarchical_gplvm(const MatrixRef& Y, const HierarchicalFitOptions& options,
                                             const IterationCallback& callback) {
  HierarchicalObjective objective(Y, options);
  const detail::TrainingRun run = detail::run_training([&](const Vector& t, Vector* g) { return objective(t, g); },
                                                       objective.initial_theta(), options.optimizer,
                                                       options.minimize, callback);
  const MinimizeResult& m = run.result;
  return HierarchicalFitResult{objective.model(m.x), run.status, m.iterations, m.evaluations, m.history};
}

}  // namespace gplvm_ik
