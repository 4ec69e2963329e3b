// The hierarchical GP-LVM model (hierarchical.hpp): its consistency checks,
// prediction through the root and the parts, and its file.
#include "gplvm_ik/hierarchical.hpp"

#include <algorithm>
#include <set>
#include <sstream>
#include <utility>

#include "detail/binary_io.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"

namespace gplvm_ik {

namespace {

constexpr char kHierarchicalKind[4] = {'H', 'G', 'P', 'L'};

}  // namespace

Index validate_hierarchical_parts(const std::vector<std::pair<std::string, std::vector<Index>>>& parts,
                                  Index output_dim) {
  if (parts.empty()) detail::fail("a hierarchical GP-LVM needs at least one part");
  std::set<std::string> names;
  Index total = 0;
  for (const auto& [name, columns] : parts) {
    if (name.empty()) detail::fail("every part needs a name; part " + std::to_string(names.size()) + " has none");
    if (!names.insert(name).second) detail::fail("part name '" + name + "' is used twice");
    if (columns.empty()) detail::fail("part '" + name + "' has no columns");
    for (size_t k = 0; k < columns.size(); ++k) {
      if (columns[k] < 0) detail::fail("part '" + name + "' has a negative column " + std::to_string(columns[k]));
      if (k > 0 && columns[k] <= columns[k - 1]) detail::fail("part '" + name + "': its columns must be sorted and unique");
    }
    total += static_cast<Index>(columns.size());
  }
  const Index d = output_dim >= 0 ? output_dim : total;
  std::vector<int> owner(static_cast<size_t>(std::max(d, total)), -1);
  for (size_t i = 0; i < parts.size(); ++i)
    for (Index c : parts[i].second) {
      if (c >= d) {
        std::ostringstream s;
        s << "part '" << parts[i].first << "' names column " << c << ", outside the pose's D = " << d << " columns";
        detail::fail(s.str());
      }
      if (owner[static_cast<size_t>(c)] >= 0) {
        std::ostringstream s;
        s << "column " << c << " is in both part '" << parts[static_cast<size_t>(owner[static_cast<size_t>(c)])].first
          << "' and part '" << parts[i].first << "': parts must be disjoint";
        detail::fail(s.str());
      }
      owner[static_cast<size_t>(c)] = static_cast<int>(i);
    }
  for (Index c = 0; c < d; ++c)
    if (owner[static_cast<size_t>(c)] < 0) {
      std::ostringstream s;
      s << "column " << c << " of the pose's D = " << d << " columns is in no part: parts must cover every column";
      detail::fail(s.str());
    }
  return d;
}

namespace {

Index checked_cover(const std::vector<HierarchicalPart>& parts) {
  std::vector<std::pair<std::string, std::vector<Index>>> spec;
  for (const HierarchicalPart& p : parts) spec.emplace_back(p.name, p.columns);
  return validate_hierarchical_parts(spec, -1);
}

}  // namespace

HierarchicalGplvm::HierarchicalGplvm(std::vector<HierarchicalPart> parts, ScaledGplvm root)
    : parts_(std::move(parts)), root_(std::move(root)) {
  output_dim_ = checked_cover(parts_);
  const Index n = root_.num_points();
  if (root_.dynamics().enabled() || root_.back_constraints().enabled())
    detail::fail("the root model must be a scaled GPLVM without dynamics or back constraints");
  if (!(root_.w().array() == 1.0).all()) detail::fail("the root model's output scales w must all be 1");
  Index leaf = 0;
  for (const HierarchicalPart& p : parts_) {
    const ScaledGplvm& m = p.model;
    if (m.num_points() != n) {
      std::ostringstream s;
      s << "part '" << p.name << "' has N = " << m.num_points() << " frames; the root has " << n;
      detail::fail(s.str());
    }
    if (m.output_dim() != static_cast<Index>(p.columns.size())) {
      std::ostringstream s;
      s << "part '" << p.name << "' models " << m.output_dim() << " columns but lists " << p.columns.size();
      detail::fail(s.str());
    }
    if (m.dynamics().enabled() || m.back_constraints().enabled())
      detail::fail("part '" + p.name + "' must be a scaled GPLVM without dynamics or back constraints");
    leaf += m.latent_dim();
  }
  if (root_.output_dim() != leaf) {
    std::ostringstream s;
    s << "the root's Y must be the parts' latent points side by side, [N, sum q_i] = [" << n << ", " << leaf
      << "]; got " << detail::shape_of(root_.Y());
    detail::fail(s.str());
  }
  Index col = 0;
  for (const HierarchicalPart& p : parts_) {
    if (root_.Y().middleCols(col, p.model.latent_dim()) != p.model.X())
      detail::fail("the root's Y columns " + std::to_string(col) + ".." +
                   std::to_string(col + p.model.latent_dim() - 1) + " must equal part '" + p.name +
                   "'s latent points X");
    col += p.model.latent_dim();
  }
  set_sequences(root_.sequences());
}

void HierarchicalGplvm::set_sequences(std::vector<Sequence> sequences) {
  root_.set_sequences(sequences);
  for (HierarchicalPart& p : parts_) p.model.set_sequences(sequences);
}

void HierarchicalGplvm::set_rig_json(std::string description) {
  if (!detail::valid_utf8(description)) detail::fail("the rig description must be UTF-8 text");
  rig_json_ = std::move(description);
}

Matrix HierarchicalGplvm::Y() const {
  Matrix Y(num_points(), output_dim_);
  for (const HierarchicalPart& p : parts_)
    for (size_t k = 0; k < p.columns.size(); ++k) Y.col(p.columns[k]) = p.model.Y().col(static_cast<Index>(k));
  return Y;
}

Matrix HierarchicalGplvm::latent() const {
  Matrix Z(num_points(), latent_dim());
  Z << root_.X(), root_.Y();
  return Z;
}

Matrix HierarchicalGplvm::predict(const MatrixRef& X0) const {
  if (X0.cols() != root_latent_dim()) {
    std::ostringstream s;
    s << "X0 must be [M, q_0] with q_0 = " << root_latent_dim() << "; got " << detail::shape_of(X0);
    detail::fail(s.str());
  }
  const Matrix leaf = root_.predict(X0).mean;  // [M, sum q_i]
  Matrix out(X0.rows(), output_dim_);
  Index col = 0;
  for (const HierarchicalPart& p : parts_) {
    const Matrix mean = p.model.predict(leaf.middleCols(col, p.model.latent_dim())).mean;
    for (size_t k = 0; k < p.columns.size(); ++k) out.col(p.columns[k]) = mean.col(static_cast<Index>(k));
    col += p.model.latent_dim();
  }
  return out;
}

namespace {

void put_blob(detail::ByteWriter& w, const std::string& blob) {
  w.u64(blob.size());
  w.raw(blob);
}

std::string get_blob(detail::ByteReader& r, const char* name) {
  const std::uint64_t size = r.u64();
  if (size > r.remaining()) r.truncated(name);
  return r.raw(static_cast<std::size_t>(size), name);
}

std::string hierarchical_payload(const HierarchicalGplvm& model) {
  detail::ByteWriter w;
  w.u64(model.parts().size());
  for (const HierarchicalPart& p : model.parts()) {
    w.text(p.name);
    w.u64(p.columns.size());
    for (Index c : p.columns) w.u64(static_cast<std::uint64_t>(c));
    put_blob(w, detail::scaled_gplvm_payload(p.model));
  }
  put_blob(w, detail::scaled_gplvm_payload(model.root()));
  w.text(model.rig_json());
  return w.bytes();
}

HierarchicalGplvm parse_hierarchical(const std::string& payload, const std::string& what) {
  detail::ByteReader r(payload, what);
  const std::uint64_t count = r.u64();
  if (count > r.remaining() / 24) r.truncated("the parts");
  std::vector<HierarchicalPart> parts;
  for (std::uint64_t i = 0; i < count; ++i) {
    std::string name = r.text("a part's name");
    const std::uint64_t ncols = r.u64();
    if (ncols > r.remaining() / 8) r.truncated("a part's columns");
    std::vector<Index> columns(static_cast<size_t>(ncols));
    for (Index& c : columns) {
      const std::uint64_t v = r.u64();
      if (v > (std::uint64_t{1} << 40)) throw FileFormatError(what + " names an impossible column " + std::to_string(v));
      c = static_cast<Index>(v);
    }
    ScaledGplvm model = detail::parse_scaled_gplvm(get_blob(r, "a part's model"), what + " (part '" + name + "')");
    parts.push_back(HierarchicalPart{std::move(name), std::move(columns), std::move(model)});
  }
  ScaledGplvm root = detail::parse_scaled_gplvm(get_blob(r, "the root model"), what + " (root)");
  std::string rig = r.text("the rig description");
  if (r.remaining() != 0) r.truncated("the end of the model record");
  try {
    HierarchicalGplvm model(std::move(parts), std::move(root));
    model.set_rig_json(std::move(rig));
    return model;
  } catch (const std::invalid_argument& e) {
    throw FileFormatError(what + " holds an invalid model: " + e.what());
  }
}

}  // namespace

void HierarchicalGplvm::save(const std::string& path) const {
  detail::write_container(path, kHierarchicalKind, hierarchical_payload(*this));
}

HierarchicalGplvm HierarchicalGplvm::load(const std::string& path) {
  return parse_hierarchical(detail::read_container(path, kHierarchicalKind), "model file '" + path + "'");
}

std::string hierarchical_to_bytes(const HierarchicalGplvm& model) {
  return detail::container_bytes(kHierarchicalKind, hierarchical_payload(model));
}

HierarchicalGplvm hierarchical_from_bytes(const std::string& bytes) {
  return parse_hierarchical(detail::parse_container(bytes, kHierarchicalKind, "model bytes"), "model bytes");
}

}  // namespace gplvm_ik
