#pragma once
// One libFuzzer body for a file reader: the input is tried as a whole file
// and, wrapped in a valid container (magic, version, kind, size, checksum),
// as a payload, so that mutations reach the record parser behind the
// checksum. The documented errors (FileFormatError, std::invalid_argument
// for shapes) are fine; any other exception, a crash, a sanitizer report or
// a leak is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "gplvm_ik/errors.hpp"

namespace gplvm_ik::fuzz {

std::uint64_t fnv1a64(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::string container(const char kind[4], const std::string& payload) {
  std::string out("GPLVMIK\x1a", 8);
  auto put = [&](std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  };
  put(1, 4);
  out.append(kind, 4);
  put(payload.size(), 8);
  out += payload;
  put(fnv1a64(payload), 8);
  return out;
}

template <typename Reader>
int run(const std::uint8_t* data, std::size_t size, const char kind[4], Reader read) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  for (const std::string& input : {bytes, container(kind, bytes)}) {
    try {
      read(input);
    } catch (const FileFormatError&) {
    } catch (const std::invalid_argument&) {
    }
  }
  return 0;
}

}  // namespace gplvm_ik::fuzz
