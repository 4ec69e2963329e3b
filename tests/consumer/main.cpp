// A C++ host of gplvm_ik without Python: loads a model and a skeleton saved
// from Python, and either predicts poses at latent points or streams a
// trajectory of hand targets through the IK solver, frame by frame, as a
// real-time program would.
//
//   gplvm_ik_consumer predict MODEL X.csv OUT.csv
//       OUT.csv: per latent point the D predicted pose values, then the
//       predictive variance.
//   gplvm_ik_consumer stream MODEL SKELETON TARGETS.csv OUT.csv [--max-ms B]
//                     [EFFECTOR ...] [--orientation EFFECTOR ...]
//       TARGETS.csv: per row (frame) x, y, z of each EFFECTOR (default
//       right_hand), then w, x, y, z of each --orientation effector (a
//       headset's rotation, say: `gplvm-ik solve --targets` reads the same
//       layout), fed one frame at a time to a gplvm_ik::IkStream (the warm
//       start and a dynamics model's recent frames stay inside it),
//       optionally with a per-frame budget of B ms (IkOptions::max_seconds).
//       OUT.csv: per frame the latent point, then the pose. Prints per-frame
//       latency percentiles, effector errors, the frames the budget cut
//       short, and where the time goes. `ik` is the same without a budget.
//   gplvm_ik_consumer parallel MODEL SKELETON TARGETS.csv THREADS
//       THREADS paths (the targets, each shifted a little), solved one by
//       one, then at once: by IkSolver::solve_trajectories and by THREADS
//       std::threads sharing one solver, each with its own IkStream, and as
//       THREADS avatars of one scene stepped together by an IkStreams (its
//       per-frame latency printed). Exit 0 when every answer is
//       bit-identical to the serial one (the ThreadSanitizer run of
//       `make sanitize` uses this).
// Numbers are written with 17 significant digits (exact).
#include <gplvm_ik/gplvm_ik.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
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
    if (args.size() >= 5 && (args[0] == "ik" || args[0] == "stream")) {
      const gplvm_ik::ScaledGplvm model = gplvm_ik::ScaledGplvm::load(args[1]);
      const gplvm_ik::Skeleton skeleton = gplvm_ik::Skeleton::load(args[2]);
      const gplvm_ik::Matrix targets = read_csv(args[3]);
      gplvm_ik::IkOptions options;
      std::vector<std::string> effectors, oriented;
      for (size_t i = 5; i < args.size(); ++i) {
        if (args[i] == "--max-ms" && i + 1 < args.size() && args[0] == "stream") {
          options.max_seconds = std::stod(args[++i]) / 1e3;
          if (!(options.max_seconds >= 0)) throw std::runtime_error("--max-ms must be >= 0");
        } else if (args[i] == "--orientation" && i + 1 < args.size()) {
          oriented.push_back(args[++i]);
        } else if (args[i].rfind("--", 0) == 0) {
          throw std::runtime_error("unknown option " + args[i]);
        } else {
          effectors.push_back(args[i]);
        }
      }
      if (effectors.empty()) effectors.push_back("right_hand");
      const auto E = static_cast<gplvm_ik::Index>(effectors.size());
      std::vector<gplvm_ik::Index> orient_of;  // per --orientation: its effector's goal
      for (const std::string& name : oriented) {
        const auto at = std::find(effectors.begin(), effectors.end(), name);
        if (at == effectors.end()) throw std::runtime_error("--orientation " + name + " is not among the effectors");
        orient_of.push_back(static_cast<gplvm_ik::Index>(at - effectors.begin()));
      }
      const auto columns = 3 * E + 4 * static_cast<gplvm_ik::Index>(oriented.size());
      if (targets.cols() != columns)
        throw std::runtime_error("targets must have " + std::to_string(columns) +
                                 " columns (x, y, z per effector, then w, x, y, z per orientation goal)");
      const gplvm_ik::IkSolver solver(model, skeleton, effectors, options);
      gplvm_ik::IkStream stream(solver);  // allocated once (its workspace too), reused every frame
      std::vector<gplvm_ik::IkGoal> goals(static_cast<size_t>(E));
      std::vector<double> latency_ms, errors;
      double max_angle = 0;
      std::FILE* out = std::fopen(args[4].c_str(), "w");
      if (!out) throw std::runtime_error("cannot write " + args[4]);
      int infeasible = 0, deadline = 0;
      double model_s = 0, kinematics_s = 0, solve_s = 0;
      long evaluations = 0;
      for (gplvm_ik::Index t = 0; t < targets.rows(); ++t) {
        for (gplvm_ik::Index e = 0; e < E; ++e) goals[static_cast<size_t>(e)].target = targets.row(t).segment<3>(3 * e);
        for (size_t k = 0; k < orient_of.size(); ++k) {
          gplvm_ik::IkGoal& g = goals[static_cast<size_t>(orient_of[k])];
          const auto q = targets.row(t).segment<4>(3 * E + 4 * static_cast<gplvm_ik::Index>(k));
          g.has_orientation = true;
          g.orientation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
        }
        const auto start = std::chrono::steady_clock::now();
        const gplvm_ik::IkResult r = stream.step(goals);
        latency_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
        errors.push_back(r.error);
        max_angle = std::max(max_angle, r.orientation_error);
        infeasible += r.status == gplvm_ik::IkStatus::Infeasible;
        deadline += r.status == gplvm_ik::IkStatus::Deadline;
        model_s += r.model_seconds;
        kinematics_s += r.kinematics_seconds;
        solve_s += r.seconds;
        evaluations += r.iterations;
        for (gplvm_ik::Index i = 0; i < r.x.size(); ++i) std::fprintf(out, "%.17g,", r.x[i]);
        for (gplvm_ik::Index i = 0; i < r.y.size(); ++i)
          std::fprintf(out, i + 1 < r.y.size() ? "%.17g," : "%.17g\n", r.y[i]);
      }
      std::fclose(out);
      std::vector<double> sorted = latency_ms;
      std::sort(sorted.begin(), sorted.end());
      auto pct = [&](double p) { return sorted[static_cast<size_t>(p * static_cast<double>(sorted.size() - 1) + 0.5)]; };
      double mean_err = 0, max_err = 0;
      for (double e : errors) {
        mean_err += e / static_cast<double>(errors.size());
        max_err = std::max(max_err, e);
      }
      std::printf("gplvm_ik %s: %lld frames, model N=%lld D=%lld\n", gplvm_ik::kVersion,
                  static_cast<long long>(targets.rows()), static_cast<long long>(model.num_points()),
                  static_cast<long long>(model.output_dim()));
      std::printf("latency per frame (ms): p50 %.3f  p95 %.3f  p99 %.3f  max %.3f\n", pct(0.5), pct(0.95), pct(0.99),
                  sorted.back());
      std::printf("effector error (file units): mean %.3g  max %.3g; %d frame(s) out of reach\n", mean_err, max_err,
                  infeasible);
      if (!oriented.empty())
        std::printf("orientation error (degrees): max %.3g\n", max_angle * 180.0 / 3.14159265358979323846);
      if (std::isfinite(options.max_seconds))
        std::printf("budget %.3f ms per frame: %d frame(s) cut short (status deadline), the slowest %.2fx the budget\n",
                    1e3 * options.max_seconds, deadline, sorted.back() / (1e3 * options.max_seconds));
      std::printf("where the time goes: %.1f objective evaluations per frame; GP model %.0f%%, kinematics %.0f%%, "
                  "SLSQP and the rest %.0f%%\n",
                  static_cast<double>(evaluations) / static_cast<double>(targets.rows()), 100 * model_s / solve_s,
                  100 * kinematics_s / solve_s, 100 * (1 - (model_s + kinematics_s) / solve_s));
      return 0;
    }
    if (args.size() == 5 && args[0] == "parallel") {
      const gplvm_ik::ScaledGplvm model = gplvm_ik::ScaledGplvm::load(args[1]);
      const gplvm_ik::Skeleton skeleton = gplvm_ik::Skeleton::load(args[2]);
      const gplvm_ik::Matrix targets = read_csv(args[3]);
      const int threads = std::stoi(args[4]);
      if (targets.cols() != 3 || threads < 1) throw std::runtime_error("targets must have 3 columns, THREADS >= 1");
      const gplvm_ik::IkSolver solver(model, skeleton, {"right_hand"});
      std::vector<gplvm_ik::Matrix> paths;
      for (int i = 0; i < threads; ++i) {
        gplvm_ik::Matrix p = targets;
        p.rowwise() += Eigen::RowVector3d(0.002 * i, -0.001 * i, 0.0015 * i) * solver.scale();
        paths.push_back(p);
      }
      const gplvm_ik::Vector w = gplvm_ik::Vector::Zero(1), x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
      std::vector<gplvm_ik::TrajectoryResult> serial;
      gplvm_ik::IkWorkspace ws(solver);
      for (const auto& p : paths) serial.push_back(solver.solve_trajectory(p, w, x0, y0, ws));
      const std::vector<gplvm_ik::TrajectoryResult> pooled =
          solver.solve_trajectories(paths, w, x0, y0, static_cast<unsigned>(threads));
      std::vector<gplvm_ik::TrajectoryResult> streamed(paths.size());
      std::vector<std::thread> pool;
      for (size_t i = 0; i < paths.size(); ++i)
        pool.emplace_back([&, i] {
          gplvm_ik::IkStream stream(solver);
          streamed[i] = stream.steps(paths[i], w);
        });
      for (auto& th : pool) th.join();
      // The same paths as avatars of one scene: an IkStreams stepped once a
      // frame for all of them, on THREADS threads that wait between frames.
      const auto K = static_cast<gplvm_ik::Index>(paths.size()), T = targets.rows();
      gplvm_ik::IkStreams avatars(solver, K, static_cast<unsigned>(threads));
      std::vector<gplvm_ik::IkResult> results;
      std::vector<double> frame_ms;
      gplvm_ik::Matrix frame(K, 3);
      bool same_avatars = true;
      for (gplvm_ik::Index t = 0; t < T; ++t) {
        for (gplvm_ik::Index k = 0; k < K; ++k) frame.row(k) = paths[static_cast<size_t>(k)].row(t);
        const auto start = std::chrono::steady_clock::now();
        avatars.step(frame, w, gplvm_ik::Matrix(), gplvm_ik::Vector(), results);
        frame_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
        for (gplvm_ik::Index k = 0; k < K; ++k)
          same_avatars = same_avatars && results[static_cast<size_t>(k)].y == serial[static_cast<size_t>(k)].Y.row(t).transpose();
      }
      std::sort(frame_ms.begin(), frame_ms.end());
      bool same = same_avatars;
      for (size_t i = 0; i < paths.size(); ++i)
        same = same && serial[i].Y == pooled[i].Y && serial[i].X == pooled[i].X && serial[i].Y == streamed[i].Y &&
               serial[i].X == streamed[i].X;
      std::printf("gplvm_ik %s: %d paths of %lld frames on %d threads: parallel = serial %s\n", gplvm_ik::kVersion,
                  threads, static_cast<long long>(targets.rows()), threads, same ? "(bit-identical)" : "DIFFER");
      std::printf("%lld avatars stepped together (IkStreams, %u threads): per frame p50 %.3f  p99 %.3f  max %.3f ms\n",
                  static_cast<long long>(K), avatars.threads(), frame_ms[frame_ms.size() / 2],
                  frame_ms[static_cast<size_t>(0.99 * static_cast<double>(frame_ms.size() - 1) + 0.5)], frame_ms.back());
      return same ? 0 : 1;
    }
    std::cerr << "usage: gplvm_ik_consumer predict MODEL X.csv OUT.csv\n"
                 "       gplvm_ik_consumer stream MODEL SKELETON TARGETS.csv OUT.csv [--max-ms B] [EFFECTOR ...]"
                 " [--orientation EFFECTOR ...]\n"
                 "       gplvm_ik_consumer ik MODEL SKELETON TARGETS.csv OUT.csv [EFFECTOR ...] [--orientation EFFECTOR ...]\n"
                 "       gplvm_ik_consumer parallel MODEL SKELETON TARGETS.csv THREADS\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
