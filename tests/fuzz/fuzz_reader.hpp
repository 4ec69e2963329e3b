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

#include "detail/binary_io.hpp"
#include "gplvm_ik/errors.hpp"

namespace gplvm_ik::fuzz {

template <typename Reader>
int run(const std::uint8_t* data, std::size_t size, const char kind[4], Reader read) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  for (const std::string& input : {bytes, detail::container_bytes(kind, bytes)}) {
    try {
      read(input);
    } catch (const FileFormatError&) {
    } catch (const std::invalid_argument&) {
    }
  }
  return 0;
}

}  // namespace gplvm_ik::fuzz
