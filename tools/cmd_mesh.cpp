// sokudo mesh (being written).
#include <CLI/CLI.hpp>

#include "tools/commands.h"
#include "tools/mesh_command.h"

namespace sokudo {

void add_mesh_subcommand(CLI::App& app, MeshCommand& cmd) {
  auto* m = app.add_subcommand("mesh", "Convert meshes (OBJ, PLY, STL) into meshlets in a .sok archive");
  m->add_option("inputs", cmd.inputs, "Input mesh file(s)")->required();
  m->add_option("-o,--output", cmd.output, "Output archive (.sok)")->required();
}

bool mesh_subcommand_parsed(const CLI::App& app) { return app.got_subcommand("mesh"); }

int run_mesh(MeshCommand& cmd) {
  print_error(error(ErrorCode::kUnsupported, cmd.output + ": mesh conversion is not built yet"));
  return kExitInput;
}

}  // namespace sokudo
