// Command-line parsing for sokudo-play (CLI11 costs ~8 s to compile: it lives only here).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "formats/archive/exit_codes.h"
#include "player/play_options.h"
#include "shaders/config.h"

namespace sokudo {

const char* const kPlayControls =
    "Window controls:\n"
    "  left drag      orbit            right/middle drag  pan          wheel  zoom\n"
    "  M              render mode (dvr -> mip -> iso)\n"
    "  W / S          density window: move up / down      A / D  narrow / widen\n"
    "  T              next transfer-function preset\n"
    "  , / .          previous / next time step (4D archives)\n"
    "  K              empty-space skipping on/off           O  ortho / perspective\n"
    "  P              screenshot (sokudo-play-NNNN.png)     Esc / Q  quit\n"
    "Frame time, streaming state and resident bricks are shown in the title bar.\n";

int parse_play_options(int argc, char** argv, PlayOptions& o) {
  CLI::App app{std::string("sokudo-play: stream a .sok archive and render it: volumes ray-marched, meshes drawn as\n"
                           "culled meshlets, both in one picture when the archive holds both\n\n") +
               kPlayControls};
  auto& s = o.settings;
  std::string mode = "dvr", window, size, clip, shade = "auto";
  double budget_mib = double(s.budget >> 20);
  app.add_option("archive", s.archive, "Archive (.sok)");
  app.add_option("--object", s.object, "Volume object name (default: the only volume)");
  app.add_option("--mesh", s.mesh_object, "Mesh object name (default: the only mesh)");
  app.add_option("--only", s.only, "Draw only one kind of a mixed archive: volume | mesh")
      ->check(CLI::IsMember({"volume", "mesh"}));
  app.add_flag(
      "--no-cull", [&](int64_t) { s.cull = false; }, "Draw every resident meshlet (the reference for meshlet culling)");
  app.add_flag("--stereo", s.stereo, "Two eyes (multiview), written side by side (headless)");
  app.add_option("--ipd", s.ipd, "--stereo: eye separation in model units (default: 1/20 of the scene radius)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--eye-offset", s.eye_offset, "Move the eye along the camera's right axis (model units)");
  app.add_flag("--headless", o.headless_mode, "Render without a window system (GLFW is not initialised)");
  app.add_option("--size", size, "Image size WxH (default 256x256)");
  app.add_option("--frames", o.headless.frames, "headless: frames along the camera path")->capture_default_str();
  app.add_option("--max-frames", o.headless.max_frames, "headless: cap while waiting for a complete frame")
      ->capture_default_str();
  app.add_flag("--settle", o.headless.settle,
               "headless: render every view of the path until complete before moving on (reproducible streaming)");
  app.add_option("--out", o.headless.out, "headless: write the complete frame as 8-bit RGBA PNG");
  app.add_option("--stats", o.headless.stats, "headless: write frame and streaming stats as JSON");
  app.add_option("--view", s.view, "Camera: +x|-x|+y|-y|+z|-z|iso, or a corner [+-]x[+-]y[+-]z (iso = +x+y+z)")
      ->capture_default_str();
  app.add_flag("--ortho", s.ortho, "Orthographic projection");
  app.add_option("--zoom", s.zoom, "Zoom factor")->capture_default_str();
  app.add_option("--orbit", s.orbit_deg, "Degrees the camera turns per frame (camera paths)")->capture_default_str();
  app.add_option("--time", s.time, "Time step of a 4D archive")->capture_default_str();
  app.add_flag("--play", s.play, "headless: each view along the path (--frames) shows the next time step");
  app.add_option("--mode", mode, "dvr | mip | iso")->check(CLI::IsMember({"dvr", "mip", "iso"}))->capture_default_str();
  app.add_option("--window", window, "Density window LO:HI in source units (default: the value range)");
  app.add_option("--iso", s.iso, "iso: surface value in source units (default: the window's middle)");
  app.add_option("--tf", s.tf, "Transfer-function preset: grey, hot, bone, cool-warm, steps")->capture_default_str();
  app.add_option("--lut", s.lut_file, "Transfer function from a text LUT file (r g b a per line)");
  app.add_option("--shade", shade, "Lighting: on | off | auto (iso, and dvr with --tf bone or steps)")
      ->check(CLI::IsMember({"on", "off", "auto"}))
      ->capture_default_str();
  app.add_option("--step", s.step, "Sample step: dvr in units of the smallest voxel spacing, mip and iso in voxels")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag(
      "--no-jitter", [&](int64_t) { s.jitter = false; },
      "Start every ray at the first voxel centre (half a step in for steps below 1)");
  app.add_option("--lod-bias", s.lod_bias, "Sample this many levels coarser than the pixel footprint needs")
      ->check(CLI::Range(0.0, 16.0))
      ->capture_default_str();
  app.add_flag(
      "--no-skip", [&](int64_t) { s.skip = false; }, "Turn empty-space skipping off");
  app.add_option("--clip", clip, "Clip box x0,y0,z0,x1,y1,z1 in voxels");
  app.add_option("--budget", budget_mib, "GPU memory budget in MiB (never exceeded)")->capture_default_str();
  app.add_option("--threads", s.threads, "Streaming worker threads (default: all cores)");
  app.add_option("--evict-after", s.evict_after, "Evict bricks unseen for this many frames")->capture_default_str();
  app.add_option(
      "--renderer", s.renderer,
      "Force a renderer (see --list-renderers); a,b names one per kind (volumes, meshes); auto: the registry's choice");
  app.add_flag("--list-renderers", o.list_renderers, "List renderers with supported yes/no and why");
  app.add_option("--quit-after", s.quit_after, "window: quit after N frames (scripted runs)");
  app.add_option("--screenshot-cmd", s.screenshot_cmd, "window: shell command run once before the last frame");
  app.add_flag("--validation", s.validation, "Enable the Vulkan validation layer when installed");
  app.add_flag(
      "--no-pipeline-cache", [&](int64_t) { s.pipeline_cache = false; },
      "Neither read nor write the pipeline cache ($XDG_CACHE_HOME/sokudo, else ~/.cache/sokudo)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  auto fail = [](const std::string& m) {
    std::fprintf(stderr, "sokudo-play: %s\n", m.c_str());
    return kExitUsage;
  };
  s.shade = shade == "on" ? 1 : shade == "off" ? 0 : -1;
  s.mode = mode == "mip" ? SOKUDO_MODE_MIP : mode == "iso" ? SOKUDO_MODE_ISO : SOKUDO_MODE_DVR;
  if (!size.empty()) {
    unsigned w = 0, h = 0;
    char x = 0;
    if (std::sscanf(size.c_str(), "%u%c%u", &w, &x, &h) != 3 || (x != 'x' && x != 'X') || w == 0 || h == 0 ||
        w > 16384 || h > 16384)
      return fail("--size: expected WxH, e.g. 256x256, got '" + size + "'");
    s.width = w, s.height = h;
  }
  if (!window.empty()) {
    double lo, hi;
    char c = 0;
    if (std::sscanf(window.c_str(), "%lf%c%lf", &lo, &c, &hi) != 3 || c != ':' || !(hi > lo))
      return fail("--window: expected LO:HI with LO < HI, got '" + window + "'");
    s.window = std::make_pair(lo, hi);
  }
  if (!clip.empty()) {
    std::array<double, 6> b;
    if (std::sscanf(clip.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5]) != 6)
      return fail("--clip: expected x0,y0,z0,x1,y1,z1");
    s.clip = b;
  }
  if (!(budget_mib > 0)) return fail("--budget must be positive");
  s.budget = uint64_t(budget_mib * 1048576.0);
  if (o.headless.frames == 0) return fail("--frames must be at least 1");
  if (o.headless.max_frames < o.headless.frames) o.headless.max_frames = o.headless.frames;
  if (!o.list_renderers && s.archive.empty()) return fail("an archive is required (see --help)");
  if (s.stereo && !o.headless_mode) return fail("--stereo renders headless only (both eyes side by side in the PNG)");
  return -1;
}

}  // namespace sokudo
