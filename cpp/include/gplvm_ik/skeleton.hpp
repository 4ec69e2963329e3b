#pragma once
// A joint tree with a feature layout, its forward kinematics and the
// analytic Jacobian of effector positions (docs method.md sections 1 and 4).
//
// Pose vector y (GLOSSARY.md): first 3 numbers per translated joint (added
// to that joint's bone offset; the root's position), then one quaternion
// (w, x, y, z) per rotated joint, in the orders given at construction.
// Quaternions need not be unit: FK normalises q / |q| and the Jacobian goes
// through that normalisation. Joints without a quaternion keep their fixed
// local rotation.
//
// With velocity columns (velocity_fps > 0, style-based IK's velocity
// features) y carries, after those pose_dim() entries, as many more: entry
// pose_dim() + i is the finite-difference rate fps (y_t[i] - y_{t-1}[i]) of
// pose entry i (the root's linear velocity, and each quaternion's rate
// q' = q omega / 2, which gives the joint's angular velocity omega; kept in
// this form so that it is linear in the pose). FK ignores them.
//
//   R_j = R_parent(j) R(q_j)      P_j = P_parent(j) + R_parent(j) (o_j + t_j)
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik {

struct Effector {
  std::string name;
  Index joint = 0;                                    // the joint it is attached to
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in that joint's frame
};

class Skeleton;

// Per-call scratch for FK and Jacobians (world rotations and positions of
// every joint). One per thread; after construction nothing is allocated.
class SkeletonWorkspace {
 public:
  explicit SkeletonWorkspace(const Skeleton& skeleton);
  std::vector<Eigen::Matrix3d> rotation;  // [J] world rotations
  std::vector<Eigen::Vector3d> position;  // [J] world positions
};

class Skeleton {
 public:
  // names[J], parents[J] (-1 for a root; a parent precedes its children),
  // offsets[J, 3] bone vectors in the parent's frame, fixed_rotations[J, 4]
  // (w, x, y, z) local rotations of joints without a quaternion in y,
  // translated_joints and rotated_joints: the feature layout (each joint at
  // most once in each list), effectors: named points on joints,
  // velocity_fps: the rate of velocity columns (0: none; see above).
  Skeleton(std::vector<std::string> names, std::vector<Index> parents, const MatrixRef& offsets,
           const MatrixRef& fixed_rotations, std::vector<Index> translated_joints,
           std::vector<Index> rotated_joints, std::vector<Effector> effectors = {}, double velocity_fps = 0.0);

  Index num_joints() const { return static_cast<Index>(names_.size()); }
  // D: the pose entries, and with velocity columns as many again.
  Index feature_dim() const { return velocity_fps_ > 0 ? 2 * pose_dim_ : pose_dim_; }
  // The entries FK reads: 3 per translated joint, 4 per rotated joint.
  Index pose_dim() const { return pose_dim_; }
  bool has_velocities() const { return velocity_fps_ > 0; }
  double velocity_fps() const { return velocity_fps_; }
  const std::vector<std::string>& names() const { return names_; }
  const std::vector<Index>& parents() const { return parents_; }
  const Matrix& offsets() const { return offsets_; }                 // [J, 3]
  const Matrix& fixed_rotations() const { return fixed_rotations_; } // [J, 4]
  const std::vector<Index>& translated_joints() const { return translated_; }
  const std::vector<Index>& rotated_joints() const { return rotated_; }
  const std::vector<Effector>& effectors() const { return effectors_; }

  // Index of a joint or effector by name; std::invalid_argument listing the
  // names that exist when it is unknown.
  Index joint_index(const std::string& name) const;
  Index effector_index(const std::string& name) const;

  // First entry of joint j's translation (or quaternion) in y, or -1.
  Index translation_slot(Index joint) const { return trans_slot_[static_cast<size_t>(joint)]; }
  Index rotation_slot(Index joint) const { return rot_slot_[static_cast<size_t>(joint)]; }

  // World rotation and position of every joint into ws (no allocation).
  void forward(const VectorRef& y, SkeletonWorkspace& ws) const;

  // World position of effector e; fills ws along the effector's chain only.
  Eigen::Vector3d effector_position(const VectorRef& y, Index e, SkeletonWorkspace& ws) const;

  // J[3, D] = d effector position / d y, analytic, into a preallocated J.
  // Returns the effector position. No allocation.
  Eigen::Vector3d effector_jacobian(const VectorRef& y, Index e, SkeletonWorkspace& ws,
                                    Eigen::Ref<Matrix> J) const;

  // Jw[3, D]: the effector frame's world angular velocity per dy
  // (omega = Jw dy), analytic; the effector frame is its joint's frame.
  // Call after effector_position / effector_jacobian filled ws for e.
  void effector_angular_jacobian(const VectorRef& y, Index e, const SkeletonWorkspace& ws,
                                 Eigen::Ref<Matrix> Jw) const;

  // Allocating conveniences.
  Matrix joint_positions(const VectorRef& y) const;          // [J, 3]
  Matrix joint_positions_batch(const MatrixRef& Y) const;    // [T, 3 J], joint j in columns 3j..3j+2
  Matrix effector_positions(const MatrixRef& Y, Index e) const;  // [T, 3]
  // World orientations [T, 4] (w, x, y, z, w >= 0) of effector e's frame
  // (its joint's frame): what an orientation goal on e compares.
  Matrix effector_orientations(const MatrixRef& Y, Index e) const;
  Matrix effector_jacobian(const VectorRef& y, Index e) const;   // [3, D]

  // Versioned binary file, as for models (io.hpp); save is atomic.
  void save(const std::string& path) const;
  static Skeleton load(const std::string& path);
  // The same file's bytes in memory.
  std::string to_bytes() const;
  static Skeleton from_bytes(const std::string& bytes);

 private:
  std::string payload() const;
  static Skeleton parse(const std::string& payload, const std::string& what);
  void check_pose(const VectorRef& y) const;
  void forward_joint(const VectorRef& y, Index j, SkeletonWorkspace& ws) const;

  std::vector<std::string> names_;
  std::vector<Index> parents_;
  Matrix offsets_, fixed_rotations_;
  std::vector<Eigen::Matrix3d> fixed_matrices_;
  std::vector<Index> translated_, rotated_;
  std::vector<Effector> effectors_;
  std::vector<std::vector<Index>> chains_;  // per effector: root ... joint
  std::vector<Index> trans_slot_, rot_slot_;
  Index pose_dim_ = 0;
  double velocity_fps_ = 0;
};

}  // namespace gplvm_ik
