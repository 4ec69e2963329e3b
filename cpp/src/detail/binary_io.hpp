#pragma once
// The container shared by every gplvm_ik file (layout in io.hpp): a byte
// buffer written little-endian, and a bounds-checked reader that reports
// truncation instead of reading past the end.
#include <cstdint>
#include <cstring>
#include <string>

#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

static_assert(sizeof(double) == 8, "doubles must be IEEE-754 binary64");

inline std::uint64_t fnv1a64(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

// Well-formed UTF-8 as Python decodes it: no overlong forms, no
// surrogates, nothing past U+10FFFF.
inline bool valid_utf8(const std::string& s) {
  const std::size_t size = s.size();
  for (std::size_t i = 0; i < size;) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      ++i;
      continue;
    }
    int n = 0;
    unsigned char lo = 0x80, hi = 0xbf;  // the allowed range of the second byte
    if (c >= 0xc2 && c <= 0xdf) n = 1;
    else if (c >= 0xe0 && c <= 0xef) n = 2, lo = c == 0xe0 ? 0xa0 : 0x80, hi = c == 0xed ? 0x9f : 0xbf;
    else if (c >= 0xf0 && c <= 0xf4) n = 3, lo = c == 0xf0 ? 0x90 : 0x80, hi = c == 0xf4 ? 0x8f : 0xbf;
    else return false;
    if (i + static_cast<std::size_t>(n) >= size) return false;
    for (int k = 1; k <= n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + static_cast<std::size_t>(k)]);
      if (k == 1 ? (b < lo || b > hi) : (b >> 6) != 0x2) return false;
    }
    i += static_cast<std::size_t>(n) + 1;
  }
  return true;
}

class ByteWriter {
 public:
  void u32(std::uint32_t v) { put(v, 4); }
  void u64(std::uint64_t v) { put(v, 8); }
  void f64(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, 8);
    put(bits, 8);
  }
  void matrix(const Matrix& m) {
    u64(static_cast<std::uint64_t>(m.rows()));
    u64(static_cast<std::uint64_t>(m.cols()));
    for (Index i = 0; i < m.size(); ++i) f64(m.data()[i]);
  }
  void vector(const Vector& v) {
    u64(static_cast<std::uint64_t>(v.size()));
    for (Index i = 0; i < v.size(); ++i) f64(v[i]);
  }
  void text(const std::string& s) {
    u64(s.size());
    bytes_ += s;
  }
  void raw(const std::string& s) { bytes_ += s; }
  const std::string& bytes() const { return bytes_; }

 private:
  void put(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes_.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  }
  std::string bytes_;
};

class ByteReader {
 public:
  ByteReader(const std::string& bytes, std::string what) : bytes_(bytes), what_(std::move(what)) {}
  std::uint32_t u32() { return static_cast<std::uint32_t>(get(4)); }
  std::uint64_t u64() { return get(8); }
  double f64() {
    const std::uint64_t bits = get(8);
    double v;
    std::memcpy(&v, &bits, 8);
    return v;
  }
  Matrix matrix(const char* name) {
    const std::uint64_t rows = u64(), cols = u64();
    need_elements(rows, cols, name);
    Matrix m(static_cast<Index>(rows), static_cast<Index>(cols));
    for (Index i = 0; i < m.size(); ++i) m.data()[i] = f64();
    return m;
  }
  Vector vector(const char* name) {
    const std::uint64_t size = u64();
    need_elements(size, 1, name);
    Vector v(static_cast<Index>(size));
    for (Index i = 0; i < v.size(); ++i) v[i] = f64();
    return v;
  }
  // A string field; it must be UTF-8 (names end up in Python strings).
  std::string text(const char* name) {
    const std::uint64_t size = u64();
    if (size > remaining()) truncated(name);
    std::string s = bytes_.substr(pos_, size);
    pos_ += size;
    if (!valid_utf8(s)) throw FileFormatError(what_ + " is corrupted (" + name + " is not UTF-8 text)");
    return s;
  }
  std::string raw(std::size_t n, const char* name) {
    if (n > remaining()) truncated(name);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  std::size_t remaining() const { return bytes_.size() - pos_; }
  [[noreturn]] void truncated(const char* name) const {
    throw FileFormatError(what_ + " is truncated or corrupted (while reading " + name + ")");
  }

 private:
  // rows * cols doubles must fit in what is left; and neither dimension may
  // exceed the bytes left (an empty matrix of 2^62 columns would still cost
  // a loop over them).
  void need_elements(std::uint64_t rows, std::uint64_t cols, const char* name) {
    if (rows > remaining() || cols > remaining() || (cols != 0 && rows > remaining() / 8 / cols)) truncated(name);
  }
  std::uint64_t get(int n) {
    if (remaining() < static_cast<std::size_t>(n)) truncated("a field");
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes_[pos_ + i])) << (8 * i);
    pos_ += n;
    return v;
  }
  const std::string& bytes_;
  std::string what_;
  std::size_t pos_ = 0;
};

// Wraps a payload in the container (magic, version, kind, size, checksum)
// and writes it atomically: to a temporary file beside path, then renamed.
void write_container(const std::string& path, const char kind[4], const std::string& payload);

// Reads and checks the container; returns the payload.
std::string read_container(const std::string& path, const char kind[4]);
// The same for bytes in memory (what names them in errors), and the
// container around a payload.
std::string parse_container(const std::string& bytes, const char kind[4], const std::string& what);
std::string container_bytes(const char kind[4], const std::string& payload);
// The 4-byte kind tag of a container's bytes (at least its first 16),
// after checking its magic and version.
std::string container_kind(const std::string& bytes, const std::string& what);

}  // namespace gplvm_ik::detail

namespace gplvm_ik {
class ScaledGplvm;
}

namespace gplvm_ik::detail {

// A scaled GPLVM's record (io.cpp), which the hierarchical model's file
// embeds once per part and for the root.
std::string scaled_gplvm_payload(const ScaledGplvm& model);
ScaledGplvm parse_scaled_gplvm(const std::string& payload, const std::string& what);

}  // namespace gplvm_ik::detail
