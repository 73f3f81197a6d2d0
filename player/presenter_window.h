// Window presenter: a GLFW window with an orbit / zoom / pan camera on the mouse and the keys
// listed in kPlayControls. Each frame the ray-marched image is blitted (scaled) onto the
// swapchain image; the title shows frame time, streaming state and residency.
#pragma once

#include "player/player_session.h"

namespace sokudo {

int run_window(const PlayerSettings& s, PlayerSession::Clock::time_point start);

}  // namespace sokudo
