// A C++ host of gplvm_ik without Python: loads a model saved from Python and
// predicts poses at latent points read from a CSV file.
//
//   gplvm_ik_consumer predict MODEL X.csv OUT.csv
//
// OUT.csv holds one row per latent point: the D predicted pose values, then
// the predictive variance, printed with 17 significant digits (exact).
#include <gplvm_ik/gplvm_ik.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

gplvm_ik::Matrix read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::vector<std::vector<double>> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<double> row;
    std::stringstream s(line);
    std::string cell;
    while (std::getline(s, cell, ',')) row.push_back(std::stod(cell));
    if (!rows.empty() && row.size() != rows.front().size()) throw std::runtime_error("ragged CSV " + path);
    rows.push_back(std::move(row));
  }
  gplvm_ik::Matrix m(static_cast<gplvm_ik::Index>(rows.size()),
                     rows.empty() ? 0 : static_cast<gplvm_ik::Index>(rows.front().size()));
  for (gplvm_ik::Index i = 0; i < m.rows(); ++i)
    for (gplvm_ik::Index j = 0; j < m.cols(); ++j) m(i, j) = rows[i][j];
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::vector<std::string> args(argv + 1, argv + argc);
    if (args.size() == 4 && args[0] == "predict") {
      const gplvm_ik::ScaledGplvm model = gplvm_ik::ScaledGplvm::load(args[1]);
      const gplvm_ik::Prediction pred = model.predict(read_csv(args[2]));
      std::FILE* out = std::fopen(args[3].c_str(), "w");
      if (!out) throw std::runtime_error("cannot write " + args[3]);
      for (gplvm_ik::Index i = 0; i < pred.mean.rows(); ++i) {
        for (gplvm_ik::Index j = 0; j < pred.mean.cols(); ++j) std::fprintf(out, "%.17g,", pred.mean(i, j));
        std::fprintf(out, "%.17g\n", pred.variance[i]);
      }
      std::fclose(out);
      std::cout << "gplvm_ik " << gplvm_ik::kVersion << ": model N=" << model.num_points()
                << " D=" << model.output_dim() << " q=" << model.latent_dim() << ", predicted "
                << pred.mean.rows() << " poses\n";
      return 0;
    }
    std::cerr << "usage: gplvm_ik_consumer predict MODEL X.csv OUT.csv\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
