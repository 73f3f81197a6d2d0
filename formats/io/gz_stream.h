// GzStream: a buffered sequential reader over zlib's gzread, which reads gzip files and plain
// files alike. The mesh readers use it for lines (text formats) and exact byte counts (binary).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

class GzStream {
 public:
  static Result<std::unique_ptr<GzStream>> open(const std::string& path);
  ~GzStream();
  GzStream(const GzStream&) = delete;
  GzStream& operator=(const GzStream&) = delete;

  // The next line without its "\n" / "\r\n"; the view lives until the next call. A last line
  // without a line ending is returned too. False at the end of the data or on error (status()).
  bool next_line(std::string_view& line);
  // Exactly n bytes, or an error naming what was being read (truncated file, I/O error).
  Status read_exact(void* dst, size_t n, const std::string& what);
  // Makes n bytes available without consuming them; null when fewer remain (or on error).
  const unsigned char* peek(size_t n);
  void advance(size_t n) {
    begin_ += n;
    consumed_ += n;
  }
  // Up to n bytes; 0 at the end.
  size_t read_some(void* dst, size_t n);
  // Uncompressed bytes consumed so far, and whether everything has been consumed.
  uint64_t position() const { return consumed_; }
  bool at_end();
  const Status& status() const { return status_; }
  const std::string& path() const { return path_; }

 private:
  GzStream() = default;
  bool fill();  // appends more data to the buffer; false at the end or on error

  std::string path_;
  void* gz_ = nullptr;
  std::vector<char> buf_;
  size_t begin_ = 0, end_ = 0;
  uint64_t consumed_ = 0;
  bool eof_ = false;
  Status status_;
};

}  // namespace sokudo
