// sokudo mesh: OBJ / PLY / STL inputs -> one mesh object (a part per input, group or solid) of
// meshlets in a .sok archive; --append adds it to an existing archive (rewritten atomically).
#include <CLI/CLI.hpp>
#include <signal.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <mutex>

#include "formats/archive/archive_copy.h"
#include "formats/archive/archive_reader.h"
#include "formats/archive/archive_writer.h"
#include "tools/commands.h"
#include "tools/mesh_command.h"
#include "tools/mesh_converter.h"
#include "tools/mesh_out_of_core.h"
#include "tools/peak_memory.h"
#include "tools/progress.h"

namespace sokudo {

void add_mesh_subcommand(CLI::App& app, MeshCommand& cmd) {
  auto* m = app.add_subcommand("mesh", "Convert meshes (OBJ, PLY, STL) into meshlets in a .sok archive");
  m->add_option("inputs", cmd.inputs, "Input mesh file(s): .obj, .ply, .ply.gz, .stl; several become parts of one mesh")
      ->required();
  m->add_option("-o,--output", cmd.output, "Output archive (.sok)")->required();
  m->add_flag("--append", cmd.append, "Add the mesh to an existing archive (rewritten atomically)");
  m->add_option("--name", cmd.name, "Object name (default 'mesh')");
  m->add_option("--max-vertices", cmd.max_vertices, "Vertices per meshlet (3..256)")
      ->check(CLI::Range(3, 256))
      ->capture_default_str();
  m->add_option("--max-triangles", cmd.max_triangles, "Triangles per meshlet (1..256)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  m->add_option("--positions", cmd.positions, "f32 (exact) or q16 (16 bits per axis in the page box)")
      ->check(CLI::IsMember({"f32", "q16"}))
      ->capture_default_str();
  m->add_option("--normals", cmd.normals, "f32 or oct16 (octahedral, 2 x 16 bits)")
      ->check(CLI::IsMember({"f32", "oct16"}))
      ->capture_default_str();
  m->add_option("--codec", cmd.codec, "Page payloads: none or zstd")
      ->check(CLI::IsMember({"none", "zstd"}))
      ->capture_default_str();
  m->add_option("--zstd-level", cmd.zstd_level, "zstd level (1..22)")->check(CLI::Range(1, 22))->capture_default_str();
  m->add_option("--weld-tolerance", cmd.weld_tolerance,
                "STL welding: corners within this distance per axis merge (model units; 0 = equal coordinates)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  m->add_option("--crease-angle", cmd.crease_angle,
                "Computed normals: split vertices where faces differ by more (degrees; 180 = smooth)")
      ->check(CLI::Range(0.0, 180.0))
      ->capture_default_str();
  m->add_flag("--recompute-normals", cmd.recompute_normals, "Ignore the file's normals (OBJ vn, PLY nx ny nz)");
  m->add_option("--cone-weight", cmd.cone_weight,
                "Clusterizer trade-off between meshlet size and normal-cone spread (0..1)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  m->add_option("--memory", cmd.memory_mib,
                "Convert out of core within about this many MiB (STL, PLY, OBJ): spatial cells through a scratch "
                "file beside the output, for meshes larger than memory")
      ->check(CLI::Range(64u, 1u << 30));
  m->add_option("--cell-triangles", cmd.cell_triangles,
                "Out of core: the most triangles a cell should hold (default: what --memory allows); for tuning")
      ->check(CLI::PositiveNumber);
  m->add_option("--threads", cmd.threads, "Worker threads (default: all cores)");
  m->add_flag("-q,--quiet", cmd.quiet, "No progress bar and no summary");
}

bool mesh_subcommand_parsed(const CLI::App& app) { return app.got_subcommand("mesh"); }

namespace {

const char* normal_source_name(sok::NormalSource s) {
  switch (s) {
    case sok::NormalSource::kFile:
      return "from the file";
    case sok::NormalSource::kAreaWeighted:
      return "area-weighted";
    default:
      return "from the file, missing ones area-weighted";
  }
}

void print_summary(const MeshConvertSummary& s, const MeshCommand& c, const std::vector<std::string>& inputs) {
  std::printf("mesh '%s' <- %s%s\n", s.object_name.c_str(), inputs[0].c_str(),
              inputs.size() > 1 ? (" (+" + std::to_string(inputs.size() - 1) + " files)").c_str() : "");
  for (size_t i = 0; i < s.descriptions.size(); ++i) std::printf("  input       %s\n", s.descriptions[i].c_str());
  std::printf("  triangles   %llu stored of %llu read (%llu faces); %llu degenerate dropped\n",
              (unsigned long long)s.triangles, (unsigned long long)s.input_triangles, (unsigned long long)s.polygons,
              (unsigned long long)s.degenerate);
  std::printf("  vertices    %llu distinct; %llu welded (tolerance %g)\n", (unsigned long long)s.vertices,
              (unsigned long long)s.welded, c.weld_tolerance);
  std::printf("  meshlets    %llu in %u pages, %u part%s; %.1f vertices, %.1f triangles per meshlet (limits %u / %u)\n",
              (unsigned long long)s.meshlets, s.pages, s.parts, s.parts == 1 ? "" : "s",
              s.meshlets ? double(s.meshlet_vertices) / double(s.meshlets) : 0.0,
              s.meshlets ? double(s.triangles) / double(s.meshlets) : 0.0, c.max_vertices, c.max_triangles);
  std::printf("  bounds      [%g, %g, %g] .. [%g, %g, %g], mean meshlet radius %g\n", s.bounds_min[0], s.bounds_min[1],
              s.bounds_min[2], s.bounds_max[0], s.bounds_max[1], s.bounds_max[2], s.mean_radius);
  std::string crease;
  if (s.crease_angle > 0 && s.crease_angle < 180)
    crease = ", split at creases over " + std::to_string(int(std::lround(s.crease_angle))) + " degrees (" +
             std::to_string(s.split_vertices) + " vertices added)";
  else if (s.crease_angle >= 180)
    crease = ", smooth";
  std::printf("  positions   %s, max position error %.6g model units%s; normals %s, %s%s\n", c.positions.c_str(),
              s.position_error, s.position_error == 0 ? " (exact)" : "", c.normals.c_str(),
              normal_source_name(s.normal_source), crease.c_str());
  if (s.cells > 0)
    std::printf(
        "  out of core %llu cells (largest %llu triangles), %llu copies of triangles across cell borders, "
        "spill %s in %llu runs, partition %.2f s\n",
        (unsigned long long)s.cells, (unsigned long long)s.largest_cell, (unsigned long long)s.cut_triangles,
        human_bytes(double(s.spill_bytes)).c_str(), (unsigned long long)s.spill_runs, s.partition_seconds);
  std::printf("  payload     %s in pages (%s), read %.2f s, meshlets %.2f s, pages %.2f s\n",
              human_bytes(double(s.payload_bytes)).c_str(), c.codec.c_str(), s.read_seconds, s.build_seconds,
              s.write_seconds);
}

}  // namespace

int run_mesh(MeshCommand& cmd) {
  signal(SIGXFSZ, SIG_IGN);
  std::unique_ptr<tbb::global_control> threads;
  if (cmd.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(cmd.threads));
  MeshConvertOptions o;
  o.meshlets.max_vertices = cmd.max_vertices;
  o.meshlets.max_triangles = cmd.max_triangles;
  o.meshlets.cone_weight = cmd.cone_weight;
  o.positions = cmd.positions == "q16" ? sok::PositionFormat::kQ16 : sok::PositionFormat::kF32;
  o.normals = cmd.normals == "f32" ? sok::NormalFormat::kF32 : sok::NormalFormat::kOct16;
  o.codec = cmd.codec == "none" ? sok::Codec::kNone : sok::Codec::kZstd;
  o.zstd_level = cmd.zstd_level;
  o.weld_tolerance = cmd.weld_tolerance;
  o.normal_options.crease_angle = cmd.crease_angle;
  o.normal_options.recompute = cmd.recompute_normals;
  if (!cmd.name.empty()) {
    if (cmd.name.size() > 63) {
      print_error(error(ErrorCode::kInvalidArgument, "--name is longer than 63 bytes"));
      return kExitUsage;
    }
    o.object_name = cmd.name;
  }

  std::unique_ptr<Archive> previous;
  if (cmd.append) {
    auto a = Archive::open(cmd.output);
    if (!a) {
      print_error(a.status());
      return exit_code_for(a.status(), false);
    }
    previous = std::move(*a);
    if (cmd.name.empty() && previous->find_object(o.object_name))
      o.object_name += "_" + std::to_string(previous->object_count());
    if (previous->find_object(o.object_name)) {
      print_error(
          error(ErrorCode::kInvalidArgument, cmd.output + ": already holds an object named '" + o.object_name + "'"));
      return kExitUsage;
    }
  }
  auto w = ArchiveWriter::create(cmd.output);
  if (!w) {
    print_error(w.status());
    return exit_code_for(w.status(), true);
  }
  ArchiveWriter& writer = **w;
  if (previous) {
    Status s = copy_archive_objects(*previous, writer);
    if (!s.is_ok()) {
      print_error(s);
      return exit_code_for(s, true);
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  ProgressBar bar("meshlets " + o.object_name, 1, !cmd.quiet);
  std::mutex bar_mutex;  // progress arrives from worker threads
  o.progress = [&](uint64_t d, uint64_t t) {
    std::unique_lock<std::mutex> lock(bar_mutex, std::try_to_lock);
    if (lock.owns_lock()) bar.update(d, t);
  };
  Result<MeshConvertSummary> sum = MeshConvertSummary{};
  uint64_t memory = uint64_t(cmd.memory_mib) << 20;
  if (!memory && !cmd.cell_triangles) {
    const WholeMeshEstimate e = estimate_whole_mesh(cmd.inputs);
    memory = automatic_mesh_memory(e, physical_memory_bytes());
    if (memory && !cmd.quiet)
      std::printf(
          "held whole, this mesh would take about %s of this machine's %s: converting out of core within %s "
          "(--memory sets it)\n",
          human_bytes(double(e.bytes)).c_str(), human_bytes(double(physical_memory_bytes())).c_str(),
          human_bytes(double(memory)).c_str());
  }
  if (memory || cmd.cell_triangles) {
    OutOfCoreOptions ooc;
    if (memory) ooc.memory_bytes = memory;
    ooc.cell_triangles = cmd.cell_triangles;
    sum = convert_mesh_out_of_core(cmd.inputs, o, ooc, cmd.output, writer);
  } else {
    sum = convert_mesh(cmd.inputs, o, writer);
  }
  bar.finish();
  if (!sum) {
    print_error(sum.status());
    return exit_code_for(sum.status(), sum.status().code() == ErrorCode::kIo);
  }
  Status s = writer.publish();
  if (!s.is_ok()) {
    print_error(s);
    return kExitOutput;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!cmd.quiet) {
    print_summary(*sum, cmd, cmd.inputs);
    std::printf("archive %s: %s, %.2f s, %.2f M triangles/s, peak memory %s\n", cmd.output.c_str(),
                human_bytes(double(writer.bytes_written())).c_str(), secs,
                secs > 0 ? double(sum->triangles) / secs / 1e6 : 0.0, human_bytes(double(peak_rss_bytes())).c_str());
  }
  return kExitOk;
}

}  // namespace sokudo
