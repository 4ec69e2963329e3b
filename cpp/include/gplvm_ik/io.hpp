#pragma once
// Model files. Layout (all integers and doubles little-endian):
//   8 bytes  magic "GPLVMIK\x1a"
//   u32      format version (kFormatVersion)
//   4 bytes  kind tag ("SGPL" for a scaled GPLVM, "HGPL" for a
//            hierarchical GP-LVM, hierarchical.hpp)
//   u64      payload size in bytes
//   payload  (kind-specific; doubles stored as their IEEE-754 bits: exact)
//   u64      FNV-1a 64 checksum of the payload
// A file that is truncated, has another magic, kind or version, or fails
// the checksum is rejected with FileFormatError naming the problem.
#include <cstdint>
#include <string>

#include "gplvm_ik/scaled_gplvm.hpp"

namespace gplvm_ik {

inline constexpr std::uint32_t kFormatVersion = 1;

void save_model(const ScaledGplvm& model, const std::string& path);
ScaledGplvm load_model(const std::string& path);
// The same file's bytes in memory (for hosts that embed models, and fuzzing).
std::string model_to_bytes(const ScaledGplvm& model);
ScaledGplvm model_from_bytes(const std::string& bytes);
// Which model a file holds, from its header: "scaled" (ScaledGplvm::load)
// or "hierarchical" (HierarchicalGplvm::load). FileFormatError for a file
// that is not a model file of this version.
std::string model_file_kind(const std::string& path);

}  // namespace gplvm_ik
