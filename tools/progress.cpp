#include "tools/progress.h"

#include <unistd.h>

#include <cstdio>

#include "tools/commands.h"
#include "tools/peak_memory.h"

namespace sokudo {

ProgressBar::ProgressBar(std::string label, uint64_t bytes_per_unit, bool enabled)
    : label_(std::move(label)), bytes_per_unit_(bytes_per_unit), enabled_(enabled && isatty(2)) {
  start_ = last_ = std::chrono::steady_clock::now();
}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::update(uint64_t done, uint64_t total) {
  if (!enabled_ || total == 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (done < total && now - last_ < std::chrono::milliseconds(100)) return;
  last_ = now;
  const double secs = std::chrono::duration<double>(now - start_).count();
  const double frac = double(done) / double(total);
  const double rate = secs > 0 ? double(done) * double(bytes_per_unit_) / secs : 0;
  const double eta = frac > 0 ? secs * (1 - frac) / frac : 0;
  char bar[31];
  const int fill = int(frac * 30);
  for (int i = 0; i < 30; ++i) bar[i] = i < fill ? '#' : '.';
  bar[30] = 0;
  std::fprintf(stderr, "\r%s [%s] %5.1f%%  %s/s  ETA %.0fs   ", label_.c_str(), bar, frac * 100,
               human_bytes(rate).c_str(), eta);
  std::fflush(stderr);
  drawn_ = true;
}

void ProgressBar::finish() {
  if (drawn_) std::fprintf(stderr, "\n");
  drawn_ = false;
}

uint64_t peak_rss_bytes() { return process_peak_rss_bytes(); }

std::string human_bytes(double b) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (b >= 1024 && u < 4) {
    b /= 1024;
    ++u;
  }
  char s[32];
  std::snprintf(s, sizeof s, u == 0 ? "%.0f %s" : "%.2f %s", b, units[u]);
  return s;
}

int exit_code_for(const Status& s, bool writing) {
  switch (s.code()) {
    case ErrorCode::kOk:
      return kExitOk;
    case ErrorCode::kInvalidArgument:
      return kExitUsage;
    case ErrorCode::kNotFound:
    case ErrorCode::kFormat:
    case ErrorCode::kUnsupported:
    case ErrorCode::kOutOfRange:
      return kExitInput;
    case ErrorCode::kChecksum:
      return kExitDamaged;
    case ErrorCode::kIo:
      return writing ? kExitOutput : kExitInput;
    case ErrorCode::kInternal:
      return kExitInternal;
    case ErrorCode::kAborted:
      return kExitOutput;  // nothing was published
  }
  return kExitInternal;
}

void print_error(const Status& s) { std::fprintf(stderr, "sokudo: error: %s\n", s.to_string().c_str()); }

}  // namespace sokudo
