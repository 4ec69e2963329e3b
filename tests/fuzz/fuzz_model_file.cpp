// libFuzzer: gplvm_ik::model_from_bytes, the model file reader.
#include "fuzz_reader.hpp"
#include "gplvm_ik/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return gplvm_ik::fuzz::run(data, size, "SGPL", [](const std::string& bytes) {
    const gplvm_ik::ScaledGplvm model = gplvm_ik::model_from_bytes(bytes);
    // A model that loads must predict finite values at its own points.
    const gplvm_ik::Prediction p = model.predict(model.X().topRows(std::min<gplvm_ik::Index>(2, model.num_points())));
    if (!p.mean.allFinite() || !p.variance.allFinite()) std::abort();
  });
}
