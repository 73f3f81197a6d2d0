// Headless presenter: renders without any window system (GLFW is never initialised).
// Renders `frames` frames (turning the camera by orbit_deg per frame), then keeps rendering the
// last view until a frame is complete (no requested brick missing), at most max_frames in all,
// and writes that frame as PNG and the stats as JSON. With `settle`, every view of the path is
// rendered until complete (or until the budget is full of pages it draws) before the camera moves
// on, so what streams (and the stats) follows the camera, not how fast the disk and the workers were.
#pragma once

#include <string>

#include "player/player_session.h"

namespace sokudo {

struct HeadlessOptions {
  uint32_t frames = 1, max_frames = 2000;
  bool settle = false;
  std::string out, stats;
};

// Returns the process exit code (formats/archive/exit_codes.h): kExitOk, or kExitIncomplete when
// no complete frame was reached within max_frames.
int run_headless(const PlayerSettings& s, const HeadlessOptions& h, PlayerSession::Clock::time_point start);

}  // namespace sokudo
