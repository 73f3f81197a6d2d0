// PlayerSettings: what sokudo-play was asked to draw and how (filled by play_cli.cpp; read by the
// session and by every layer).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>

#include "shaders/config.h"

namespace sokudo {

struct PlayerSettings {
  std::string archive, object, renderer;
  std::string mesh_object;  // --mesh: the mesh object (default: the only one)
  std::string only;         // "", "volume" or "mesh": draw one kind of a mixed archive
  uint32_t width = 256, height = 256;
  int mode = 0;  // SOKUDO_MODE_*
  std::string view = "iso";
  bool ortho = false;
  double zoom = 1, orbit_deg = 0;
  uint32_t time = 0;
  bool play = false;  // headless: each view along the path shows the next time step (4D playback)
  double step = 1;
  double lod_bias = 0;  // levels coarser than the pixels need (the budget may add more)
  bool jitter = true, skip = true;
  bool cull = true;       // meshlet culling (--no-cull draws every resident meshlet)
  bool stereo = false;    // two eyes, side by side
  double ipd = -1;        // eye separation in model units (< 0: 1/20 of the scene radius)
  double eye_offset = 0;  // mono: moves the eye along the camera's right axis (model units)
  std::optional<std::pair<double, double>> window;
  std::optional<double> iso;
  std::string tf = "grey", lut_file;
  int shade = -1;                             // --shade: 1 on, 0 off, -1 auto (shade_by_default)
  std::optional<std::array<double, 6>> clip;  // x0,y0,z0,x1,y1,z1 in level-0 voxels
  uint64_t budget = 256ull << 20;
  int threads = 0;
  uint32_t evict_after = 60;
  bool validation = false;
  bool pipeline_cache = true;  // the VkPipelineCache kept on disk (player/vk_pipeline_cache.h)
  // Window only (scripted runs and tests): quit after this many frames (0: never), and run this
  // shell command (e.g. a screenshot of the X screen) once before the last frame.
  uint32_t quit_after = 0;
  std::string screenshot_cmd;
};

// --shade auto: iso surfaces are lit, and dvr with the presets that draw opaque tissue (bone,
// steps); the emission ramps (grey, hot, cool-warm), LUT files (whose colours the user chose) and
// mip are not.
inline bool shade_by_default(const PlayerSettings& s) {
  if (s.mode == SOKUDO_MODE_ISO) return true;
  if (s.mode != SOKUDO_MODE_DVR || !s.lut_file.empty()) return false;
  return s.tf == "bone" || s.tf == "steps";
}
// Whether the rays are lit: --shade on, or auto and shade_by_default.
inline bool shaded(const PlayerSettings& s) { return s.shade > 0 || (s.shade < 0 && shade_by_default(s)); }

}  // namespace sokudo
