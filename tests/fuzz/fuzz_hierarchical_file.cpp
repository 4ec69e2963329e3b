// libFuzzer: gplvm_ik::hierarchical_from_bytes, the hierarchical model file
// reader (which embeds a scaled GPLVM record per part and for the root).
#include "fuzz_reader.hpp"
#include "gplvm_ik/hierarchical.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return gplvm_ik::fuzz::run(data, size, "HGPL", [](const std::string& bytes) {
    const gplvm_ik::HierarchicalGplvm model = gplvm_ik::hierarchical_from_bytes(bytes);
    // A model that loads must predict finite poses at its own root points.
    const gplvm_ik::Matrix X0 = model.root().X().topRows(std::min<gplvm_ik::Index>(2, model.num_points()));
    if (!model.predict(X0).allFinite()) std::abort();
  });
}
