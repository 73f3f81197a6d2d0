// sokudo mesh: the subcommand's options and entry point (tools/cmd_mesh.cpp).
#pragma once

#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace sokudo {

struct MeshCommand {
  std::vector<std::string> inputs;
  std::string output;
  bool append = false;
  bool quiet = false;
  std::string name;
  unsigned max_vertices = 64, max_triangles = 124;
  std::string positions = "f32", normals = "oct16", codec = "zstd";
  int zstd_level = 3;
  double weld_tolerance = 0;
  double crease_angle = 30;
  bool recompute_normals = false;
  float cone_weight = 0.25f;
  int threads = 0;
  unsigned memory_mib = 0;      // 0: the mesh is held whole; else out of core within about this
  uint64_t cell_triangles = 0;  // out of core: the most triangles per cell (0: from memory_mib)
};

// Adds "mesh" to the app (called from cli_main.cpp; CLI11 for this subcommand lives in cmd_mesh.cpp).
void add_mesh_subcommand(CLI::App& app, MeshCommand& cmd);
bool mesh_subcommand_parsed(const CLI::App& app);
int run_mesh(MeshCommand& cmd);

}  // namespace sokudo
