// sokudo-play's command line, parsed in play_cli.cpp (the only file that includes CLI11).
#pragma once

#include <string>

#include "player/player_session.h"
#include "player/presenter_headless.h"

namespace sokudo {

struct PlayOptions {
  PlayerSettings settings;
  HeadlessOptions headless;
  bool headless_mode = false;
  bool list_renderers = false;
};

// The window's mouse and key bindings (also printed by --help).
extern const char* const kPlayControls;

// Parses argv. Returns -1 to go on, else the exit code (0 after --help, 1 on a usage error).
int parse_play_options(int argc, char** argv, PlayOptions& o);

}  // namespace sokudo
