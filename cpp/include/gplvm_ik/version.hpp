#pragma once
namespace gplvm_ik {
inline constexpr const char* kVersion = "0.1.0";
}  // namespace gplvm_ik
