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
};

// Adds "mesh" to the app (called from cli_main.cpp, the only file that includes CLI11).
void add_mesh_subcommand(CLI::App& app, MeshCommand& cmd);
bool mesh_subcommand_parsed(const CLI::App& app);
int run_mesh(MeshCommand& cmd);

}  // namespace sokudo
