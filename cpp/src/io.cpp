#include "gplvm_ik/io.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>

#include "detail/binary_io.hpp"
#include "gplvm_ik/errors.hpp"

#if defined(_WIN32)
#include <process.h>
#define GPLVM_IK_GETPID _getpid
#else
#include <unistd.h>
#define GPLVM_IK_GETPID getpid
#endif

namespace gplvm_ik {

namespace detail {

namespace {
constexpr char kMagic[8] = {'G', 'P', 'L', 'V', 'M', 'I', 'K', '\x1a'};

// What a kind tag holds, for the message of a file of another kind.
std::string kind_description(const std::string& kind) {
  if (kind == "SGPL") return "a scaled GPLVM ('SGPL')";
  if (kind == "HGPL") return "a hierarchical GP-LVM ('HGPL')";
  if (kind == "SKEL") return "a skeleton ('SKEL')";
  return "a '" + kind + "' record";
}
}

void write_container(const std::string& path, const char kind[4], const std::string& payload) {
  const std::string bytes = container_bytes(kind, payload);

  const std::string tmp = path + ".tmp" + std::to_string(GPLVM_IK_GETPID());
  {
    errno = 0;
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      const int err = errno;
      throw FileWriteError("cannot write '" + path + "': " + (err ? std::strerror(err) : "cannot create a file there"),
                           path, err);
    }
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      const int err = errno;
      out.close();
      std::remove(tmp.c_str());
      throw FileWriteError("writing '" + path + "' failed: " + (err ? std::strerror(err) : "disk full?") +
                               " (the previous file, if any, is unchanged)",
                           path, err);
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    throw FileWriteError("cannot replace '" + path + "': " + std::strerror(err), path, err);
  }
}

std::string read_container(const std::string& path, const char kind[4]) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("cannot open file '" + path + "'");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse_container(bytes, kind, "file '" + path + "'");
}

std::string container_bytes(const char kind[4], const std::string& payload) {
  ByteWriter w;
  w.raw(std::string(kMagic, 8));
  w.u32(kFormatVersion);
  w.raw(std::string(kind, 4));
  w.u64(payload.size());
  w.raw(payload);
  w.u64(fnv1a64(payload));
  return w.bytes();
}

namespace {

// The container's magic and version checked; returns its kind (4 bytes),
// leaving r after it.
std::string read_header(ByteReader& r, const std::string& bytes, const std::string& what) {
  if (bytes.size() < 8 || bytes.compare(0, 8, std::string(kMagic, 8)) != 0)
    throw FileFormatError(what + " is not a gplvm_ik file (bad magic)");
  r.raw(8, "magic");
  const std::uint32_t version = r.u32();
  if (version != kFormatVersion) {
    std::ostringstream s;
    s << what << " has format version " << version << "; this build reads version " << kFormatVersion;
    throw FileFormatError(s.str());
  }
  return r.raw(4, "kind");
}

}  // namespace

std::string parse_container(const std::string& bytes, const char kind[4], const std::string& what) {
  ByteReader r(bytes, what);
  const std::string got_kind = read_header(r, bytes, what);
  if (got_kind != std::string(kind, 4)) {
    const std::string want(kind, 4);
    std::string message = what + " holds " + kind_description(got_kind) + ", not " + kind_description(want);
    if (got_kind == "HGPL" && want == "SGPL")
      message += "; load it with HierarchicalGplvm::load (Python: gplvm_ik.HierarchicalGPLVM.load or gplvm_ik.load_model)";
    else if (got_kind == "SGPL" && want == "HGPL")
      message += "; load it with ScaledGplvm::load (Python: gplvm_ik.ScaledGPLVM.load or gplvm_ik.load_model)";
    throw FileFormatError(message);
  }
  const std::uint64_t size = r.u64();
  if (size > r.remaining()) r.truncated("payload");
  std::string payload = r.raw(static_cast<std::size_t>(size), "payload");
  const std::uint64_t checksum = r.u64();
  if (checksum != fnv1a64(payload)) throw FileFormatError(what + " is corrupted (checksum mismatch)");
  if (r.remaining() != 0) throw FileFormatError(what + " has trailing bytes after its checksum");
  return payload;
}

std::string container_kind(const std::string& bytes, const std::string& what) {
  ByteReader r(bytes, what);
  return read_header(r, bytes, what);
}

}  // namespace detail

namespace {
constexpr char kModelKind[4] = {'S', 'G', 'P', 'L'};
}

std::string model_file_kind(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("cannot open file '" + path + "'");
  std::string head(16, '\0');
  in.read(head.data(), 16);
  head.resize(static_cast<std::size_t>(in.gcount()));
  const std::string what = "model file '" + path + "'";
  const std::string kind = detail::container_kind(head, what);
  if (kind == "SGPL") return "scaled";
  if (kind == "HGPL") return "hierarchical";
  throw FileFormatError(what + " holds " + detail::kind_description(kind) + ", not a model");
}

namespace detail {

std::string scaled_gplvm_payload(const ScaledGplvm& model) {
  detail::ByteWriter w;
  w.matrix(model.Y());
  w.matrix(model.X());
  w.f64(model.kernel().alpha);
  w.f64(model.kernel().beta);
  w.f64(model.kernel().gamma);
  w.vector(model.w());
  w.f64(model.jitter());
  w.u64(model.trial_starts().size());
  for (Index t : model.trial_starts()) w.u64(static_cast<std::uint64_t>(t));
  // Since 0.2 (files without this part still load): the sequences, the
  // dynamics and the back constraints.
  w.u64(model.sequences().size());
  for (const auto& [a, b] : model.sequences()) {
    w.u64(static_cast<std::uint64_t>(a));
    w.u64(static_cast<std::uint64_t>(b));
  }
  const DynamicsSpec& dyn = model.dynamics();
  w.u32(static_cast<std::uint32_t>(dyn.kind));
  w.u32(static_cast<std::uint32_t>(dyn.order));
  w.f64(dyn.weight);
  w.f64(dyn.kernel.alpha);
  w.f64(dyn.kernel.gamma);
  w.f64(dyn.kernel.linear);
  w.f64(dyn.kernel.beta);
  const BackConstraints& bc = model.back_constraints();
  w.f64(bc.gamma);
  w.vector(bc.enabled() ? bc.weights : Vector());
  w.matrix(bc.enabled() ? bc.A : Matrix());
  // Since 0.3 (files without this part still load): sparse models'
  // approximation and inducing inputs.
  w.u32(static_cast<std::uint32_t>(model.approximation()));
  w.matrix(model.inducing());
  // Since 0.4 (files without this part still load): the topology prior the
  // model was trained with (kind, k, lambda).
  const TopologySpec& topo = model.topology();
  w.u32(static_cast<std::uint32_t>(topo.kind));
  w.u64(static_cast<std::uint64_t>(topo.neighbors));
  w.f64(topo.weight);
  // Since 0.5 (files without this part still load, with no rig): what the
  // model was trained on, the rig description (UTF-8 JSON text).
  w.text(model.rig_json());
  return w.bytes();
}

}  // namespace detail

namespace {
std::string model_payload(const ScaledGplvm& model) { return detail::scaled_gplvm_payload(model); }
ScaledGplvm parse_model(const std::string& payload, const std::string& what) {
  return detail::parse_scaled_gplvm(payload, what);
}
}  // namespace

void save_model(const ScaledGplvm& model, const std::string& path) {
  detail::write_container(path, kModelKind, model_payload(model));
}

ScaledGplvm load_model(const std::string& path) {
  return parse_model(detail::read_container(path, kModelKind), "model file '" + path + "'");
}

std::string model_to_bytes(const ScaledGplvm& model) { return detail::container_bytes(kModelKind, model_payload(model)); }

ScaledGplvm model_from_bytes(const std::string& bytes) {
  return parse_model(detail::parse_container(bytes, kModelKind, "model bytes"), "model bytes");
}

namespace detail {

ScaledGplvm parse_scaled_gplvm(const std::string& payload, const std::string& what) {
  detail::ByteReader r(payload, what);
  const Matrix Y = r.matrix("Y");
  const Matrix X = r.matrix("X");
  KernelParams p;
  p.alpha = r.f64();
  p.beta = r.f64();
  p.gamma = r.f64();
  const Vector w = r.vector("w");
  const double jitter = r.f64();
  const std::uint64_t n_trials = r.u64();
  if (n_trials > r.remaining() / 8) r.truncated("trial starts");
  std::vector<Index> starts(static_cast<size_t>(n_trials));
  for (Index& t : starts) t = static_cast<Index>(r.u64());
  const bool extended = r.remaining() != 0;
  std::vector<Sequence> sequences;
  DynamicsSpec dyn;
  BackConstraints bc;
  if (extended) {
    const std::uint64_t n_seq = r.u64();
    if (n_seq > r.remaining() / 16) r.truncated("sequences");
    for (std::uint64_t i = 0; i < n_seq; ++i) {
      const auto a = static_cast<Index>(r.u64());
      sequences.emplace_back(a, static_cast<Index>(r.u64()));
    }
    const std::uint32_t kind = r.u32();
    if (kind > static_cast<std::uint32_t>(DynamicsKind::Balanced))
      throw FileFormatError(what + " names an unknown dynamics kind " + std::to_string(kind));
    dyn.kind = static_cast<DynamicsKind>(kind);
    dyn.order = static_cast<int>(r.u32());
    dyn.weight = r.f64();
    dyn.kernel.alpha = r.f64();
    dyn.kernel.gamma = r.f64();
    dyn.kernel.linear = r.f64();
    dyn.kernel.beta = r.f64();
    bc.gamma = r.f64();
    bc.weights = r.vector("back-constraint pose weights");
    bc.A = r.matrix("back-constraint A");
  }
  Approximation approximation = Approximation::Exact;
  Matrix Z;
  if (extended && r.remaining() != 0) {
    const std::uint32_t kind = r.u32();
    if (kind > static_cast<std::uint32_t>(Approximation::Fitc))
      throw FileFormatError(what + " names an unknown approximation " + std::to_string(kind));
    approximation = static_cast<Approximation>(kind);
    Z = r.matrix("inducing inputs Z");
    if (approximation == Approximation::Exact && Z.size() != 0)
      throw FileFormatError(what + " holds inducing inputs for an exact model");
  }
  TopologySpec topology;
  if (extended && r.remaining() != 0) {
    const std::uint32_t kind = r.u32();
    if (kind > static_cast<std::uint32_t>(TopologyKind::Lle))
      throw FileFormatError(what + " names an unknown topology prior " + std::to_string(kind));
    topology.kind = static_cast<TopologyKind>(kind);
    const std::uint64_t k = r.u64();
    if (k > static_cast<std::uint64_t>(Y.rows()))
      throw FileFormatError(what + " names " + std::to_string(k) + " topology neighbours for " +
                            std::to_string(Y.rows()) + " frames");
    topology.neighbors = static_cast<Index>(k);
    topology.weight = r.f64();
  }
  std::string rig_json;
  if (extended && r.remaining() != 0) rig_json = r.text("the rig description");
  if (r.remaining() != 0) r.truncated("the end of the model record");
  try {
    ScaledGplvm model(Y, X, p, w, jitter, Z, approximation);
    model.set_trial_starts(std::move(starts));
    if (extended) {
      model.set_sequences(std::move(sequences));
      model.set_dynamics(dyn);
      model.set_back_constraints(std::move(bc));
      model.set_topology(topology);
      model.set_rig_json(std::move(rig_json));
    }
    return model;
  } catch (const std::invalid_argument& e) {
    throw FileFormatError(what + " holds an invalid model: " + e.what());
  } catch (const NumericalError& e) {  // its K does not factor with the jitter it was saved with
    throw FileFormatError(what + " holds an invalid model: " + e.what());
  }
}

}  // namespace detail

}  // namespace gplvm_ik
