#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/skeleton.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

// A branching 8-joint chain: root (translated + rotated), spine, neck (fixed),
// clavicle, shoulder, elbow, wrist (rotated), and a fixed finger joint.
Skeleton test_skeleton() {
  std::vector<std::string> names = {"root", "spine", "neck", "clavicle", "shoulder", "elbow", "wrist", "finger"};
  std::vector<Index> parents = {-1, 0, 1, 1, 3, 4, 5, 6};
  Matrix offsets(8, 3);
  offsets << 0, 0.9, 0, 0, 0.2, 0.01, 0, 0.25, 0, -0.05, 0.22, 0.02, -0.15, 0, 0, -0.28, 0, 0, -0.25, 0.01, 0, -0.08, 0,
      0.01;
  Matrix fixed = Matrix::Zero(8, 4);
  fixed.col(0).setOnes();
  fixed.row(2) << 0.9, 0.1, -0.2, 0.1;  // a non-trivial fixed rotation
  fixed.row(7) << 0.95, 0.0, 0.3, 0.0;
  std::vector<Effector> eff = {{"tip", 6, Eigen::Vector3d(-0.09, 0.01, 0.02)}, {"head", 2, Eigen::Vector3d(0, 0.1, 0)}};
  return Skeleton(names, parents, offsets, fixed, {0}, {0, 1, 3, 4, 5, 6}, eff);
}

Vector random_pose(const Skeleton& s, std::mt19937_64& rng) {
  Vector y = test::random_matrix(s.feature_dim(), 1, rng);
  y.head<3>() *= 0.3;
  return y;  // quaternions deliberately not unit
}

// Independent FK: homogeneous 4x4 transforms composed joint by joint.
Matrix reference_positions(const Skeleton& s, const Vector& y) {
  std::vector<Eigen::Matrix4d> T(static_cast<size_t>(s.num_joints()));
  Matrix out(s.num_joints(), 3);
  for (Index j = 0; j < s.num_joints(); ++j) {
    Eigen::Matrix4d local = Eigen::Matrix4d::Identity();
    Eigen::Vector3d t = s.offsets().row(j).transpose();
    if (s.translation_slot(j) >= 0) t += y.segment<3>(s.translation_slot(j));
    Eigen::Quaterniond q;
    if (s.rotation_slot(j) >= 0) {
      const Vector qv = y.segment<4>(s.rotation_slot(j));
      q = Eigen::Quaterniond(qv[0], qv[1], qv[2], qv[3]).normalized();
    } else {
      const auto f = s.fixed_rotations().row(j);
      q = Eigen::Quaterniond(f[0], f[1], f[2], f[3]).normalized();
    }
    local.topLeftCorner<3, 3>() = q.toRotationMatrix();
    local.topRightCorner<3, 1>() = t;
    const Index p = s.parents()[static_cast<size_t>(j)];
    T[static_cast<size_t>(j)] = p < 0 ? local : Eigen::Matrix4d(T[static_cast<size_t>(p)] * local);
    out.row(j) = T[static_cast<size_t>(j)].topRightCorner<3, 1>().transpose();
  }
  return out;
}

}  // namespace

TEST(Skeleton, LayoutAndLookup) {
  const Skeleton s = test_skeleton();
  EXPECT_EQ(s.feature_dim(), 3 + 6 * 4);
  EXPECT_EQ(s.translation_slot(0), 0);
  EXPECT_EQ(s.rotation_slot(0), 3);
  EXPECT_EQ(s.rotation_slot(2), -1);
  EXPECT_EQ(s.joint_index("elbow"), 5);
  try {
    s.joint_index("knee");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("root, spine, neck"), std::string::npos) << e.what();
  }
  EXPECT_THROW(s.effector_index("left_hand"), std::invalid_argument);
}

TEST(Skeleton, ForwardKinematicsMatchesComposedTransforms) {
  const Skeleton s = test_skeleton();
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Vector y = random_pose(s, rng);
    const Matrix P = s.joint_positions(y);
    EXPECT_LT((P - reference_positions(s, y)).cwiseAbs().maxCoeff(), 1e-13);
    SkeletonWorkspace ws(s);
    const Eigen::Vector3d tip = s.effector_position(y, 0, ws);
    s.forward(y, ws);
    EXPECT_LT((tip - (ws.position[6] + ws.rotation[6] * Eigen::Vector3d(-0.09, 0.01, 0.02))).norm(), 1e-14);
  }
}

TEST(Skeleton, BatchFkEqualsSinglePoseFk) {
  const Skeleton s = test_skeleton();
  std::mt19937_64 rng(12);
  Matrix Y(5, s.feature_dim());
  for (Index t = 0; t < 5; ++t) Y.row(t) = random_pose(s, rng).transpose();
  const Matrix batch = s.joint_positions_batch(Y);
  const Matrix tips = s.effector_positions(Y, 1);
  for (Index t = 0; t < 5; ++t) {
    const Matrix P = s.joint_positions(Y.row(t).transpose());
    for (Index j = 0; j < s.num_joints(); ++j) EXPECT_EQ(batch.row(t).segment<3>(3 * j), P.row(j));
    SkeletonWorkspace ws(s);
    s.forward(Y.row(t).transpose(), ws);
    EXPECT_LT((tips.row(t).transpose() - (ws.position[2] + ws.rotation[2] * Eigen::Vector3d(0, 0.1, 0))).norm(), 1e-14);
  }
}

TEST(Skeleton, EffectorJacobianMatchesCentralDifferences) {
  const Skeleton s = test_skeleton();
  std::mt19937_64 rng(13);
  SkeletonWorkspace ws(s);
  Matrix J(3, s.feature_dim());
  for (int trial = 0; trial < 20; ++trial) {
    const Vector y = random_pose(s, rng);
    for (Index e = 0; e < 2; ++e) {
      s.effector_jacobian(y, e, ws, J);
      const Matrix numeric = test::central_jacobian(
          [&](const Vector& v) {
            SkeletonWorkspace w2(s);
            return Vector(s.effector_position(v, e, w2));
          },
          y);
      EXPECT_LT(test::relative_error(J, numeric), 1e-7) << "effector " << e << " trial " << trial;
    }
  }
}

TEST(Skeleton, SaveLoadRoundTrip) {
  const Skeleton s = test_skeleton();
  const auto path = (std::filesystem::temp_directory_path() / "gplvm_ik_skeleton_test.skel").string();
  s.save(path);
  const Skeleton back = Skeleton::load(path);
  EXPECT_EQ(back.names(), s.names());
  EXPECT_EQ(back.parents(), s.parents());
  EXPECT_EQ(back.offsets(), s.offsets());
  EXPECT_EQ(back.fixed_rotations(), s.fixed_rotations());
  EXPECT_EQ(back.rotated_joints(), s.rotated_joints());
  ASSERT_EQ(back.effectors().size(), 2u);
  EXPECT_EQ(back.effectors()[0].offset, s.effectors()[0].offset);
  std::mt19937_64 rng(14);
  const Vector y = random_pose(s, rng);
  EXPECT_EQ(back.joint_positions(y), s.joint_positions(y));
  std::filesystem::remove(path);
}

TEST(Skeleton, RejectsBadInput) {
  const Skeleton s = test_skeleton();
  EXPECT_THROW(s.joint_positions(Vector::Zero(5)), std::invalid_argument);
  Vector y = Vector::Ones(s.feature_dim());
  y[4] = NAN;
  EXPECT_THROW(s.joint_positions(y), std::invalid_argument);
  y.setOnes();
  y.segment<4>(3).setZero();
  EXPECT_THROW(s.joint_positions(y), std::invalid_argument);
  const Matrix off = Matrix::Zero(2, 3), rot = Matrix::Constant(2, 4, 0.5);
  EXPECT_THROW(Skeleton({"a", "b"}, {-1, 1}, off, rot, {}, {}), std::invalid_argument);   // parent after child
  EXPECT_THROW(Skeleton({"a", "a"}, {-1, 0}, off, rot, {}, {}), std::invalid_argument);   // duplicate name
  EXPECT_THROW(Skeleton({"a", "b"}, {-1, 0}, off, rot, {0}, {1, 1}), std::invalid_argument);  // rotated twice
  EXPECT_THROW(Skeleton({"a", "b"}, {-1, 0}, Matrix::Zero(2, 2), rot, {}, {}), std::invalid_argument);
}

TEST(Skeleton, AngularJacobianMatchesFiniteRotations) {
  const Skeleton s = test_skeleton();
  std::mt19937_64 rng(15);
  SkeletonWorkspace ws(s);
  Matrix J(3, s.feature_dim()), Jw(3, s.feature_dim());
  for (int trial = 0; trial < 10; ++trial) {
    const Vector y = random_pose(s, rng);
    s.effector_jacobian(y, 0, ws, J);
    s.effector_angular_jacobian(y, 0, ws, Jw);
    const Eigen::Matrix3d R0 = ws.rotation[6];
    // omega_i from central differences: vee(dR R^T) of the joint's world rotation.
    Matrix numeric(3, s.feature_dim());
    for (Index i = 0; i < s.feature_dim(); ++i) {
      const double h = 1e-6 * std::max(1.0, std::abs(y[i]));
      Vector yp = y, ym = y;
      yp[i] += h;
      ym[i] -= h;
      SkeletonWorkspace wp(s), wm(s);
      s.forward(yp, wp);
      s.forward(ym, wm);
      const Eigen::Matrix3d W = (wp.rotation[6] - wm.rotation[6]) / (2 * h) * R0.transpose();
      numeric.col(i) << 0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1));
    }
    EXPECT_LT(test::relative_error(Jw, numeric), 1e-7) << "trial " << trial;
  }
}
