#include "player/presenter_headless.h"

#include <cstdio>
#include <fstream>

#include "formats/archive/exit_codes.h"
#include "player/png_writer.h"

namespace sokudo {

namespace {
constexpr int kPrefetchMs = 10000;  // per call; a view still incomplete is drawn, then prefetched again
}  // namespace

int run_headless(const PlayerSettings& s, const HeadlessOptions& h, PlayerSession::Clock::time_point start) {
  auto ps = PlayerSession::create(s, vk::DeviceOptions{}, start);
  if (!ps) {
    std::fprintf(stderr, "sokudo-play: %s\n", ps.status().to_string().c_str());
    return play_exit_code(ps.status());
  }
  PlayerSession& p = *ps.value();
  bool complete = false;
  uint32_t n = 0, view = 0;  // frames rendered, index of the current view along the path
  bool read_back = false;    // a frame was copied out for --out
  for (; n < h.max_frames; ++n) {
    const bool last_view = view + 1 >= h.frames;
    const bool copy_out = last_view && !h.out.empty();
    // A view that must end complete streams what it needs first and is then drawn once, and so
    // does the first view of a path (its first frame is complete); the other views of a path
    // without --settle are drawn as the bricks come (what streaming keeps up with).
    if (last_view || h.settle || (view == 0 && n == 0)) p.prefetch(kPrefetchMs);
    auto r = p.frame(copy_out);
    read_back |= copy_out;
    if (last_view && r.complete) {
      complete = true;
      ++n;
      break;
    }
    if (!last_view && (r.complete || r.budget_full || !h.settle)) {
      orbit(p.camera(), s.orbit_deg, 0);
      if (s.play && p.timesteps() > 1) p.set_time((p.time() + 1) % p.timesteps());
      ++view;
      continue;
    }
    // The view waits for its bricks: give the workers a moment instead of re-rendering an
    // unchanged picture.
    if (p.streaming() > 0) p.wait_for_bricks(50);
  }
  int rc = kExitOk;
  if (!complete) {
    std::fprintf(stderr, "sokudo-play: no complete frame within --max-frames %u; writing the last one\n", h.max_frames);
    rc = kExitIncomplete;
  }
  if (!h.out.empty()) {
    if (!read_back) p.frame(true);  // --max-frames ended the path early: write what this view shows
    Status st = write_png_rgba(h.out, p.readback(), p.width(), p.height());
    if (!st) {
      std::fprintf(stderr, "sokudo-play: %s\n", st.to_string().c_str());
      return kExitOutput;
    }
  }
  if (!h.stats.empty()) {
    std::ofstream f(h.stats);
    f << p.stats_json() << "\n";
    if (!f) {
      std::fprintf(stderr, "sokudo-play: %s: cannot write stats\n", h.stats.c_str());
      return kExitOutput;
    }
  }
  return rc;
}

}  // namespace sokudo
