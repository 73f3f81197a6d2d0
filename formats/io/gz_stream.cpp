#include "formats/io/gz_stream.h"

#include <zlib.h>

#include <cerrno>
#include <cstring>

namespace sokudo {

namespace {
constexpr size_t kChunk = size_t(1) << 20;
}

Result<std::unique_ptr<GzStream>> GzStream::open(const std::string& path) {
  std::unique_ptr<GzStream> s(new GzStream());
  s->path_ = path;
  errno = 0;
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) {
    return error(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                 path + ": cannot open: " + (errno ? std::strerror(errno) : "zlib could not allocate"));
  }
  gzbuffer(f, 256 * 1024);
  s->gz_ = f;
  s->buf_.resize(kChunk);
  return s;
}

GzStream::~GzStream() {
  if (gz_) gzclose(static_cast<gzFile>(gz_));
}

bool GzStream::fill() {
  if (eof_ || !status_.is_ok()) return false;
  if (begin_ > 0) {
    std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  if (buf_.size() - end_ < kChunk / 2) buf_.resize(buf_.size() + kChunk);
  const size_t want = std::min<size_t>(buf_.size() - end_, size_t(1) << 30);
  const int n = gzread(static_cast<gzFile>(gz_), buf_.data() + end_, unsigned(want));
  if (n < 0) {
    int err = 0;
    const char* msg = gzerror(static_cast<gzFile>(gz_), &err);
    status_ = error(err == Z_ERRNO ? ErrorCode::kIo : ErrorCode::kFormat,
                    path_ + ": read failed at byte " + std::to_string(consumed_ + (end_ - begin_)) + ": " +
                        (err == Z_ERRNO ? std::strerror(errno) : msg));
    return false;
  }
  if (n == 0) {
    eof_ = true;
    int err = 0;
    const char* msg = gzerror(static_cast<gzFile>(gz_), &err);
    if (err != Z_OK && err != Z_BUF_ERROR) {
      status_ = error(ErrorCode::kFormat, path_ + ": " + msg);
    } else if (err == Z_BUF_ERROR) {
      status_ = error(ErrorCode::kFormat, path_ + ": gzip stream is truncated");
    }
    return false;
  }
  end_ += size_t(n);
  return true;
}

bool GzStream::next_line(std::string_view& line) {
  size_t scan = begin_;
  for (;;) {
    const char* nl = static_cast<const char*>(std::memchr(buf_.data() + scan, '\n', end_ - scan));
    if (nl) {
      size_t len = size_t(nl - (buf_.data() + begin_));
      const size_t take = len + 1;
      if (len > 0 && buf_[begin_ + len - 1] == '\r') --len;
      line = std::string_view(buf_.data() + begin_, len);
      begin_ += take;
      consumed_ += take;
      return true;
    }
    const size_t have = end_ - begin_;
    if (!fill()) {
      if (!status_.is_ok() || end_ == begin_) return false;
      size_t len = end_ - begin_;
      if (buf_[begin_ + len - 1] == '\r') --len;
      line = std::string_view(buf_.data() + begin_, len);
      consumed_ += end_ - begin_;
      begin_ = end_;
      return true;
    }
    scan = begin_ + have;
  }
}

const unsigned char* GzStream::peek(size_t n) {
  while (end_ - begin_ < n) {
    if (!fill()) return nullptr;
  }
  return reinterpret_cast<const unsigned char*>(buf_.data() + begin_);
}

size_t GzStream::read_some(void* dst, size_t n) {
  char* out = static_cast<char*>(dst);
  size_t done = 0;
  while (done < n) {
    if (begin_ == end_ && !fill()) break;
    const size_t k = std::min(n - done, end_ - begin_);
    std::memcpy(out + done, buf_.data() + begin_, k);
    begin_ += k;
    consumed_ += k;
    done += k;
  }
  return done;
}

Status GzStream::read_exact(void* dst, size_t n, const std::string& what) {
  const uint64_t at = consumed_;
  const size_t got = read_some(dst, n);
  if (!status_.is_ok()) return status_;
  if (got != n) {
    return error(ErrorCode::kFormat,
                 path_ + ": truncated at byte " + std::to_string(at + got) + " while reading " + what);
  }
  return Status::ok();
}

bool GzStream::at_end() {
  if (begin_ < end_) return false;
  return !fill() || begin_ == end_;
}

}  // namespace sokudo
