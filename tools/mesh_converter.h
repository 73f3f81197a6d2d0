// MeshConverter: mesh readers -> weld (STL) -> degenerate removal -> normals -> meshlets
// (tools/meshlet_builder.h) -> pages -> ArchiveWriter, one mesh object with a part per input
// file / OBJ group / STL solid.
//
// Memory (measured, see docs/meshes.md: 54-61 MB per million triangles at 40M): the input mesh
// (positions, normals, indices) stays in memory while meshlets are built; per part the
// clusterizer adds 16 bytes per triangle (its spatial split) and its meshlet output (~5 bytes per
// triangle); pages are assembled, compressed and written in batches of kPageBatch.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "formats/archive/archive_writer.h"
#include "formats/archive/mesh_format.h"
#include "formats/io/mesh_reader.h"
#include "tools/meshlet_builder.h"

namespace sokudo {

// How vertex normals are made where the file has none (tools/crease_normals.h).
struct NormalOptions {
  double crease_angle = 30;  // degrees; vertices split where faces differ by more; 180: smooth
  bool recompute = false;    // ignore the file's normals
};

struct MeshConvertOptions {
  std::string object_name = "mesh";
  MeshletOptions meshlets;
  sok::PositionFormat positions = sok::PositionFormat::kF32;
  sok::NormalFormat normals = sok::NormalFormat::kOct16;
  sok::Codec codec = sok::Codec::kZstd;
  int zstd_level = 3;
  double weld_tolerance = 0;  // model units; 0: bitwise-equal coordinates weld
  NormalOptions normal_options;
  // Progress over the whole conversion: units done, units in all (triangles clustered + written).
  std::function<void(uint64_t done, uint64_t total)> progress;
};

struct MeshConvertSummary {
  std::string object_name;
  std::vector<std::string> descriptions;  // one per input
  uint32_t parts = 0, pages = 0;
  uint64_t input_triangles = 0, triangles = 0, vertices = 0, meshlet_vertices = 0, meshlets = 0;
  uint64_t degenerate = 0, welded = 0, polygons = 0;
  sok::NormalSource normal_source = sok::NormalSource::kFile;
  double crease_angle = 0;      // the angle computed normals were split at (0: the file's normals)
  uint64_t split_vertices = 0;  // vertices added by crease splitting
  double position_error = 0, mean_radius = 0;
  double bounds_min[3] = {0, 0, 0}, bounds_max[3] = {0, 0, 0};
  uint64_t input_bytes = 0, payload_bytes = 0;
  double read_seconds = 0, build_seconds = 0, write_seconds = 0;
  // Out-of-core conversion (tools/mesh_out_of_core.h); cells == 0 when the mesh was held whole.
  uint64_t cells = 0, largest_cell = 0;  // spatial cells converted; triangles of the largest
  uint64_t spill_bytes = 0, spill_runs = 0;
  uint64_t cut_triangles = 0;  // copies filed beyond the first: triangles across cell borders
  double partition_seconds = 0;
};

inline constexpr size_t kPageBatch = 256;

// Reads every input (one mesh object, a part per input file / group / solid) and writes it.
Result<MeshConvertSummary> convert_mesh(const std::vector<std::string>& inputs, const MeshConvertOptions& options,
                                        ArchiveWriter& writer);

struct MeshRun;

// Writes one mesh object part by part: convert_mesh adds each part's triangles at once, the
// out-of-core path (tools/mesh_out_of_core.h) a part's spatial cells one after another. The
// part, page and meshlet tables stay in memory (~64 bytes per meshlet) until finish().
class MeshObjectWriter {
 public:
  // Progress runs from units_before to units_before + 2 x triangles (clustered, then written).
  MeshObjectWriter(const MeshConvertOptions& o, uint64_t triangles, uint64_t units_before = 0);
  ~MeshObjectWriter();
  // Starts a part (name cut to the record's 63 bytes): pages added until end_part() belong to it.
  void begin_part(const std::string& name);
  // Clusters part pi of a prepared mesh (welded, degenerate triangles dropped, normals filled)
  // and appends its pages to the current part.
  Status add(const MeshInput& mesh, uint32_t pi, ArchiveWriter& writer, MeshConvertSummary& s);
  void end_part();  // a part that received no triangle is left out
  // Completes the summary's totals and appends the object with its tables.
  Status finish(MeshConvertSummary& s, ArchiveWriter& writer);

 private:
  std::unique_ptr<MeshRun> run_;
};

// True when the triangle has zero area in double precision (the degenerate-triangle rule).
bool zero_area(const float* a, const float* b, const float* c);

// The steps after reading, for tests and benchmarks: welds the STL ranges, drops degenerate
// triangles (repeated vertex or zero area in double precision), drops the vertices no triangle
// uses (the others keep their order, renumbered) and fills missing normals (split at creases
// sharper than normals.crease_angle). Returns the counts in `summary`.
Status prepare_mesh(MeshInput& mesh, double weld_tolerance, const NormalOptions& normals, MeshConvertSummary& summary);

}  // namespace sokudo
