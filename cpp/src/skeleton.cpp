#include "gplvm_ik/skeleton.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "detail/binary_io.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"

namespace gplvm_ik {

namespace {

std::string list_names(const std::vector<std::string>& names) {
  std::ostringstream s;
  for (size_t i = 0; i < names.size(); ++i) s << (i ? ", " : "") << names[i];
  return s.str();
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

constexpr char kSkeletonKind[4] = {'S', 'K', 'E', 'L'};

}  // namespace

SkeletonWorkspace::SkeletonWorkspace(const Skeleton& skeleton)
    : rotation(static_cast<size_t>(skeleton.num_joints()), Eigen::Matrix3d::Identity()),
      position(static_cast<size_t>(skeleton.num_joints()), Eigen::Vector3d::Zero()) {}

Skeleton::Skeleton(std::vector<std::string> names, std::vector<Index> parents, const MatrixRef& offsets,
                   const MatrixRef& fixed_rotations, std::vector<Index> translated_joints,
                   std::vector<Index> rotated_joints, std::vector<Effector> effectors, double velocity_fps)
    : names_(std::move(names)),
      parents_(std::move(parents)),
      offsets_(offsets),
      fixed_rotations_(fixed_rotations),
      translated_(std::move(translated_joints)),
      rotated_(std::move(rotated_joints)),
      effectors_(std::move(effectors)),
      velocity_fps_(velocity_fps) {
  const Index J = static_cast<Index>(names_.size());
  if (!(std::isfinite(velocity_fps_) && velocity_fps_ >= 0))
    detail::fail("velocity_fps must be finite and >= 0 (0: no velocity columns); got " + std::to_string(velocity_fps_));
  if (J < 1) detail::fail("a skeleton needs at least one joint");
  if (static_cast<Index>(parents_.size()) != J)
    detail::fail("parents must have one entry per joint (" + std::to_string(J) + "); got " +
                 std::to_string(parents_.size()));
  if (offsets_.rows() != J || offsets_.cols() != 3)
    detail::fail("offsets must be [J, 3] = [" + std::to_string(J) + ", 3]; got " + detail::shape_of(offsets_));
  if (fixed_rotations_.rows() != J || fixed_rotations_.cols() != 4)
    detail::fail("fixed_rotations must be [J, 4] = [" + std::to_string(J) + ", 4] (w, x, y, z); got " +
                 detail::shape_of(fixed_rotations_));
  detail::require_finite("offsets", offsets_);
  detail::require_finite("fixed_rotations", fixed_rotations_);
  for (Index j = 0; j < J; ++j) {
    for (Index k = 0; k < j; ++k)
      if (names_[static_cast<size_t>(k)] == names_[static_cast<size_t>(j)])
        detail::fail("joint name '" + names_[static_cast<size_t>(j)] + "' appears twice");
    const Index p = parents_[static_cast<size_t>(j)];
    if (p < -1 || p >= j)
      detail::fail("joint '" + names_[static_cast<size_t>(j)] + "' has parent index " + std::to_string(p) +
                   "; a parent must come before its child (or be -1 for a root)");
  }
  fixed_matrices_.resize(static_cast<size_t>(J));
  for (Index j = 0; j < J; ++j) {
    const Eigen::Vector4d q = fixed_rotations_.row(j).transpose();
    if (q.norm() < 1e-12) detail::fail("fixed rotation of joint '" + names_[static_cast<size_t>(j)] + "' is zero");
    fixed_rotations_.row(j) /= q.norm();
    fixed_matrices_[static_cast<size_t>(j)] =
        Eigen::Quaterniond(fixed_rotations_(j, 0), fixed_rotations_(j, 1), fixed_rotations_(j, 2), fixed_rotations_(j, 3))
            .toRotationMatrix();
  }
  trans_slot_.assign(static_cast<size_t>(J), -1);
  rot_slot_.assign(static_cast<size_t>(J), -1);
  Index slot = 0;
  for (Index j : translated_) {
    if (j < 0 || j >= J) detail::fail("translated joint index " + std::to_string(j) + " is out of range");
    if (trans_slot_[static_cast<size_t>(j)] >= 0)
      detail::fail("joint '" + names_[static_cast<size_t>(j)] + "' is translated twice");
    trans_slot_[static_cast<size_t>(j)] = slot;
    slot += 3;
  }
  for (Index j : rotated_) {
    if (j < 0 || j >= J) detail::fail("rotated joint index " + std::to_string(j) + " is out of range");
    if (rot_slot_[static_cast<size_t>(j)] >= 0)
      detail::fail("joint '" + names_[static_cast<size_t>(j)] + "' is rotated twice");
    rot_slot_[static_cast<size_t>(j)] = slot;
    slot += 4;
  }
  pose_dim_ = slot;
  for (size_t e = 0; e < effectors_.size(); ++e) {
    const Effector& eff = effectors_[e];
    if (eff.joint < 0 || eff.joint >= J) detail::fail("effector '" + eff.name + "' is on a joint out of range");
    if (!eff.offset.allFinite()) detail::fail("effector '" + eff.name + "' has a non-finite offset");
    for (size_t k = 0; k < e; ++k)
      if (effectors_[k].name == eff.name) detail::fail("effector name '" + eff.name + "' appears twice");
    std::vector<Index> chain;
    for (Index j = eff.joint; j >= 0; j = parents_[static_cast<size_t>(j)]) chain.push_back(j);
    chains_.emplace_back(chain.rbegin(), chain.rend());
  }
}

Index Skeleton::joint_index(const std::string& name) const {
  for (size_t j = 0; j < names_.size(); ++j)
    if (names_[j] == name) return static_cast<Index>(j);
  detail::fail("unknown joint '" + name + "'; the joints are: " + list_names(names_));
}

Index Skeleton::effector_index(const std::string& name) const {
  std::vector<std::string> known;
  for (size_t e = 0; e < effectors_.size(); ++e) {
    if (effectors_[e].name == name) return static_cast<Index>(e);
    known.push_back(effectors_[e].name);
  }
  detail::fail("unknown effector '" + name + "'; the effectors are: " + (known.empty() ? "(none)" : list_names(known)));
}

void Skeleton::check_pose(const VectorRef& y) const {
  if (y.size() != feature_dim()) {
    std::ostringstream s;
    s << "pose y must have D = " << feature_dim() << " entries for this skeleton; got " << y.size();
    detail::fail(s.str());
  }
  for (Index i = 0; i < y.size(); ++i)
    if (!std::isfinite(y[i])) detail::fail("pose y must be finite; entry " + std::to_string(i) + " is not");
}

void Skeleton::forward_joint(const VectorRef& y, Index j, SkeletonWorkspace& ws) const {
  const size_t u = static_cast<size_t>(j);
  const Index p = parents_[u];
  Eigen::Vector3d local = offsets_.row(j).transpose();
  if (trans_slot_[u] >= 0) local += y.segment<3>(trans_slot_[u]);
  Eigen::Matrix3d R;
  if (rot_slot_[u] >= 0) {
    const auto q = y.segment<4>(rot_slot_[u]);
    const double n = q.norm();
    if (!(n > 1e-12)) detail::fail("the quaternion of joint '" + names_[u] + "' in y has zero norm");
    R = Eigen::Quaterniond(q[0] / n, q[1] / n, q[2] / n, q[3] / n).toRotationMatrix();
  } else {
    R = fixed_matrices_[u];
  }
  if (p < 0) {
    ws.position[u] = local;
    ws.rotation[u] = R;
  } else {
    const size_t pu = static_cast<size_t>(p);
    ws.position[u] = ws.position[pu] + ws.rotation[pu] * local;
    ws.rotation[u] = ws.rotation[pu] * R;
  }
}

void Skeleton::forward(const VectorRef& y, SkeletonWorkspace& ws) const {
  check_pose(y);
  for (Index j = 0; j < num_joints(); ++j) forward_joint(y, j, ws);
}

Eigen::Vector3d Skeleton::effector_position(const VectorRef& y, Index e, SkeletonWorkspace& ws) const {
  check_pose(y);
  if (e < 0 || e >= static_cast<Index>(effectors_.size())) detail::fail("effector index out of range");
  for (Index j : chains_[static_cast<size_t>(e)]) forward_joint(y, j, ws);
  const Effector& eff = effectors_[static_cast<size_t>(e)];
  const size_t u = static_cast<size_t>(eff.joint);
  return ws.position[u] + ws.rotation[u] * eff.offset;
}

Eigen::Vector3d Skeleton::effector_jacobian(const VectorRef& y, Index e, SkeletonWorkspace& ws,
                                            Eigen::Ref<Matrix> J) const {
  if (J.rows() != 3 || J.cols() != feature_dim())
    detail::fail("the Jacobian must be [3, D] = [3, " + std::to_string(feature_dim()) + "]; got " +
                 detail::shape_of(J));
  const Eigen::Vector3d tip = effector_position(y, e, ws);
  J.setZero();
  for (Index j : chains_[static_cast<size_t>(e)]) {
    const size_t u = static_cast<size_t>(j);
    const Index p = parents_[u];
    const Eigen::Matrix3d R_parent = p < 0 ? Eigen::Matrix3d::Identity() : ws.rotation[static_cast<size_t>(p)];
    if (trans_slot_[u] >= 0) J.block<3, 3>(0, trans_slot_[u]) = R_parent;
    if (rot_slot_[u] >= 0) {
      // d/dq of R(q / |q|) v, v the tip in joint j's frame: the quadratic
      // extension E(q) = (w^2 - u.u) v + 2 (u.v) u + 2 w (u x v) equals R(q) v
      // on unit q, so R(q / |q|) v = E(q) / |q|^2, whose gradient is
      // (dE(qh) - 2 E(qh) qh^T) / |q| (E is homogeneous of degree 2), and
      // R_parent E(qh) is the world vector from joint j to the tip.
      const auto q = y.segment<4>(rot_slot_[u]);
      const double n = q.norm();
      const Eigen::Vector4d qh = q / n;
      const double w = qh[0];
      const Eigen::Vector3d uq = qh.tail<3>();
      const Eigen::Vector3d arm = tip - ws.position[u];
      const Eigen::Vector3d v = ws.rotation[u].transpose() * arm;
      Eigen::Matrix<double, 3, 4> dE;
      dE.col(0) = 2 * w * v + 2 * uq.cross(v);
      dE.rightCols<3>() = -2 * v * uq.transpose() + 2 * uq * v.transpose() +
                          2 * uq.dot(v) * Eigen::Matrix3d::Identity() - 2 * w * skew(v);
      J.block<3, 4>(0, rot_slot_[u]) = (R_parent * dE - 2.0 * arm * qh.transpose()) / n;
    }
  }
  return tip;
}

void Skeleton::effector_angular_jacobian(const VectorRef& y, Index e, const SkeletonWorkspace& ws,
                                         Eigen::Ref<Matrix> Jw) const {
  if (Jw.rows() != 3 || Jw.cols() != feature_dim())
    detail::fail("the angular Jacobian must be [3, D] = [3, " + std::to_string(feature_dim()) + "]; got " +
                 detail::shape_of(Jw));
  Jw.setZero();
  for (Index j : chains_[static_cast<size_t>(e)]) {
    const size_t u = static_cast<size_t>(j);
    if (rot_slot_[u] < 0) continue;
    const Index p = parents_[u];
    const Eigen::Matrix3d R_parent = p < 0 ? Eigen::Matrix3d::Identity() : ws.rotation[static_cast<size_t>(p)];
    // q' = (1/2) omega (x) q for the rotation in the parent's frame:
    // omega = 2 [-u | w I + [u]x] dq, through the normalisation of q.
    const auto q = y.segment<4>(rot_slot_[u]);
    const double n = q.norm();
    const Eigen::Vector4d qh = q / n;
    Eigen::Matrix<double, 3, 4> G;
    G.col(0) = -2 * qh.tail<3>();
    G.rightCols<3>() = 2 * (qh[0] * Eigen::Matrix3d::Identity() + skew(qh.tail<3>()));
    const Eigen::Matrix4d proj = (Eigen::Matrix4d::Identity() - qh * qh.transpose()) / n;
    Jw.block<3, 4>(0, rot_slot_[u]) = R_parent * G * proj;
  }
}

Matrix Skeleton::joint_positions(const VectorRef& y) const {
  SkeletonWorkspace ws(*this);
  forward(y, ws);
  Matrix out(num_joints(), 3);
  for (Index j = 0; j < num_joints(); ++j) out.row(j) = ws.position[static_cast<size_t>(j)].transpose();
  return out;
}

Matrix Skeleton::joint_positions_batch(const MatrixRef& Y) const {
  if (Y.cols() != feature_dim())
    detail::fail("Y must be [T, D] with D = " + std::to_string(feature_dim()) + "; got " + detail::shape_of(Y));
  SkeletonWorkspace ws(*this);
  Matrix out(Y.rows(), 3 * num_joints());
  Vector y(feature_dim());
  for (Index t = 0; t < Y.rows(); ++t) {
    y = Y.row(t).transpose();
    forward(y, ws);
    for (Index j = 0; j < num_joints(); ++j) out.row(t).segment<3>(3 * j) = ws.position[static_cast<size_t>(j)].transpose();
  }
  return out;
}

Matrix Skeleton::effector_positions(const MatrixRef& Y, Index e) const {
  if (Y.cols() != feature_dim())
    detail::fail("Y must be [T, D] with D = " + std::to_string(feature_dim()) + "; got " + detail::shape_of(Y));
  SkeletonWorkspace ws(*this);
  Matrix out(Y.rows(), 3);
  Vector y(feature_dim());
  for (Index t = 0; t < Y.rows(); ++t) {
    y = Y.row(t).transpose();
    out.row(t) = effector_position(y, e, ws).transpose();
  }
  return out;
}

Matrix Skeleton::effector_orientations(const MatrixRef& Y, Index e) const {
  if (Y.cols() != feature_dim())
    detail::fail("Y must be [T, D] with D = " + std::to_string(feature_dim()) + "; got " + detail::shape_of(Y));
  SkeletonWorkspace ws(*this);
  Matrix out(Y.rows(), 4);
  Vector y(feature_dim());
  for (Index t = 0; t < Y.rows(); ++t) {
    y = Y.row(t).transpose();
    effector_position(y, e, ws);
    const Eigen::Quaterniond q(ws.rotation[static_cast<size_t>(effectors_[static_cast<size_t>(e)].joint)]);
    const double sign = q.w() < 0 ? -1.0 : 1.0;
    out.row(t) << sign * q.w(), sign * q.x(), sign * q.y(), sign * q.z();
  }
  return out;
}

Matrix Skeleton::effector_jacobian(const VectorRef& y, Index e) const {
  SkeletonWorkspace ws(*this);
  Matrix J(3, feature_dim());
  effector_jacobian(y, e, ws, J);
  return J;
}

std::string Skeleton::payload() const {
  detail::ByteWriter w;
  w.u64(names_.size());
  for (size_t j = 0; j < names_.size(); ++j) {
    w.text(names_[j]);
    w.u64(static_cast<std::uint64_t>(parents_[j] + 1));
  }
  w.matrix(offsets_);
  w.matrix(fixed_rotations_);
  w.u64(translated_.size());
  for (Index j : translated_) w.u64(static_cast<std::uint64_t>(j));
  w.u64(rotated_.size());
  for (Index j : rotated_) w.u64(static_cast<std::uint64_t>(j));
  w.u64(effectors_.size());
  for (const Effector& e : effectors_) {
    w.text(e.name);
    w.u64(static_cast<std::uint64_t>(e.joint));
    for (int k = 0; k < 3; ++k) w.f64(e.offset[k]);
  }
  // Optional, last: files without velocity columns stay as they were.
  if (velocity_fps_ > 0) w.f64(velocity_fps_);
  return w.bytes();
}

void Skeleton::save(const std::string& path) const { detail::write_container(path, kSkeletonKind, payload()); }
std::string Skeleton::to_bytes() const { return detail::container_bytes(kSkeletonKind, payload()); }

Skeleton Skeleton::load(const std::string& path) {
  return parse(detail::read_container(path, kSkeletonKind), "skeleton file '" + path + "'");
}

Skeleton Skeleton::from_bytes(const std::string& bytes) {
  return parse(detail::parse_container(bytes, kSkeletonKind, "skeleton bytes"), "skeleton bytes");
}

Skeleton Skeleton::parse(const std::string& payload, const std::string& what) {
  detail::ByteReader r(payload, what);
  auto count = [&](const char* field) {
    const std::uint64_t n = r.u64();
    if (n > r.remaining()) r.truncated(field);
    return static_cast<size_t>(n);
  };
  const size_t J = count("joints");
  std::vector<std::string> names(J);
  std::vector<Index> parents(J);
  for (size_t j = 0; j < J; ++j) {
    names[j] = r.text("joint name");
    // Stored as parent + 1 (0: a root); an index past the joints is left for
    // the constructor to reject.
    const std::uint64_t p = r.u64();
    parents[j] = p == 0 ? -1 : static_cast<Index>(std::min<std::uint64_t>(p - 1, J));
  }
  const Matrix offsets = r.matrix("offsets");
  const Matrix fixed = r.matrix("fixed rotations");
  std::vector<Index> translated(count("translated joints")), rotated;
  for (Index& j : translated) j = static_cast<Index>(r.u64());
  rotated.resize(count("rotated joints"));
  for (Index& j : rotated) j = static_cast<Index>(r.u64());
  std::vector<Effector> effectors(count("effectors"));
  for (Effector& e : effectors) {
    e.name = r.text("effector name");
    e.joint = static_cast<Index>(r.u64());
    for (int k = 0; k < 3; ++k) e.offset[k] = r.f64();
  }
  const double velocity_fps = r.remaining() > 0 ? r.f64() : 0.0;
  if (r.remaining() != 0) r.truncated("the end of the skeleton record");
  try {
    return Skeleton(names, parents, offsets, fixed, translated, rotated, effectors, velocity_fps);
  } catch (const std::invalid_argument& e) {
    throw FileFormatError(what + " holds an invalid skeleton: " + e.what());
  }
}

}  // namespace gplvm_ik
