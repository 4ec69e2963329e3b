// libFuzzer: gplvm_ik::Skeleton::from_bytes, the skeleton file reader.
#include "fuzz_reader.hpp"
#include "gplvm_ik/skeleton.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return gplvm_ik::fuzz::run(data, size, "SKEL", [](const std::string& bytes) {
    const gplvm_ik::Skeleton s = gplvm_ik::Skeleton::from_bytes(bytes);
    // A skeleton that loads must give finite joint positions at its rest
    // pose (no translation, identity rotations) when its numbers are tame.
    gplvm_ik::Vector y = gplvm_ik::Vector::Zero(s.feature_dim());
    for (gplvm_ik::Index j : s.rotated_joints()) y[s.rotation_slot(j)] = 1.0;
    const bool tame = s.offsets().allFinite() && s.offsets().cwiseAbs().maxCoeff() < 1e100 && s.fixed_rotations().allFinite();
    if (tame && !s.joint_positions(y).allFinite()) std::abort();
  });
}
