// Checksums of headers, tables and payloads: XXH3-64 (Debian's libxxhash).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

namespace sokudo {
uint64_t checksum64(const void* data, size_t size);

// checksum64 of bytes that arrive in pieces: the same value as of their concatenation.
class Checksum64Stream {
 public:
  Checksum64Stream();
  ~Checksum64Stream();
  void add(const void* data, size_t size);
  uint64_t value() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};
}  // namespace sokudo
