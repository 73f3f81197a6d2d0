// sokudo: the command line. Parsing only (CLI11 is confined to this file); each subcommand's
// work lives in its cmd_*.cpp (see tools/commands.h).
#include <CLI/CLI.hpp>

#include <charconv>
#include <cstdio>
#include <cstring>
#include <optional>
#include <tuple>

#include "formats/archive/archive_format.h"
#include "tools/commands.h"
#include "tools/mesh_command.h"

using namespace sokudo;

namespace {

// A decimal uint64; values past 2^64-1 are a usage error rather than std::stoull's exception.
std::optional<uint64_t> parse_u64(const std::string& s) {
  uint64_t v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

std::array<uint64_t, 4> parse_dims(const std::string& s) {
  std::array<uint64_t, 4> d{0, 0, 0, 1};
  size_t i = 0, pos = 0;
  bool last = false;  // the part just read had no comma after it
  while (pos <= s.size() && i < 4) {
    const size_t comma = s.find(',', pos);
    const std::string part = s.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    if (part.empty() || part.find_first_not_of("0123456789") != std::string::npos)
      throw CLI::ValidationError("--dims", "expects X,Y,Z[,T] positive integers, got '" + s + "'");
    const auto v = parse_u64(part);
    if (!v) throw CLI::ValidationError("--dims", "'" + part + "' does not fit 64 bits in '" + s + "'");
    d[i++] = *v;
    if ((last = comma == std::string::npos)) break;
    pos = comma + 1;
  }
  if (i < 3 || !last) throw CLI::ValidationError("--dims", "expects X,Y,Z[,T], got '" + s + "'");
  return d;
}

// The strings of `volume` flags that need parsing after the command line is read.
struct VolumeFlags {
  std::string dims, dtype, endian = "little", lod = "mean", codec = "zstd", directory = "auto", spacing, origin, units;
};

CLI::App* add_volume_subcommand(CLI::App& app, VolumeCommand& vol, VolumeFlags& f) {
  auto* v = app.add_subcommand(
      "volume", "Convert a volume (raw, HDF5, NIfTI, TIFF stack, OpenVDB, OME-Zarr / Zarr) into a .sok archive");
  v->add_option("inputs", vol.inputs, "Input file(s); several TIFF files, a directory or a glob form one stack")
      ->required();
  v->add_option("-o,--output", vol.output, "Output archive (.sok)");
  v->add_option("--output-dir", vol.output_dir, "Batch: one archive DIR/<stem>.sok per input (spread over MPI ranks)");
  v->add_option("--part", vol.part,
                "Batch: convert only part I of N (0 <= I < N; input k is in part k mod N), e.g. a Slurm array task");
  v->add_flag("--resume", vol.resume, "Batch: skip archives that already exist and verify");
  v->add_flag("--append", vol.append, "Add to an existing archive (rewritten atomically)");
  v->add_option("--name", vol.name, "Object name (default: 'volume', or the file stem with several inputs)");
  v->add_option("--format", vol.reader.format, "Force the reader: raw, hdf5, nifti, tiff, vdb, zarr");
  v->add_option("--dims", f.dims, "raw: X,Y,Z[,T]");
  v->add_option("--dtype", f.dtype, "raw: u8|i8|u16|i16|u32|i32|u64|i64|f32|f64");
  v->add_option("--endian", f.endian, "raw: little|big")->check(CLI::IsMember({"little", "big"}));
  v->add_option("--offset", vol.reader.raw_offset, "raw: header bytes to skip");
  v->add_option("--dataset", vol.reader.dataset,
                "HDF5: dataset path (default /exchange/data, else the only 3D/4D dataset)");
  v->add_option("--spacing", f.spacing, "Voxel size X,Y,Z (wins over the file's own; raw inputs have none)");
  v->add_option("--origin", f.origin, "Position X,Y,Z of voxel (0,0,0)'s corner (wins over the file's own)");
  v->add_option("--units", f.units, "Spatial unit of --spacing/--origin: m, mm, um or nm")
      ->check(CLI::IsMember({"m", "mm", "um", "nm"}));
  v->add_option("--level", vol.reader.zarr_level, "OME-Zarr: the multiscales level to convert (default 0, full size)");
  v->add_option("--grid", vol.reader.grid, "OpenVDB: grid name (default: the only float grid, else the first)");
  v->add_option("--store", vol.store, "Stored type: native (lossless), u8, u16, f16, f32")->capture_default_str();
  v->add_option("--window", vol.window, "u8/u16: source window LO:HI, or auto (0.1/99.9 percentiles)");
  v->add_option("--empty-below", vol.empty_below, "Bricks with every voxel <= V are empty");
  v->add_option("--empty-band", vol.empty_band, "Bricks with every voxel in LO:HI are empty");
  v->add_option("--empty", vol.empty, "auto: Otsu threshold on the global histogram; none")
      ->check(CLI::IsMember({"auto", "none"}));
  v->add_option("--lod-filter", f.lod, "mean or max (keeps thin bright structures)")
      ->check(CLI::IsMember({"mean", "max"}))
      ->capture_default_str();
  v->add_option("--codec", f.codec, "none or zstd")->check(CLI::IsMember({"none", "zstd"}))->capture_default_str();
  v->add_option("--zstd-level", vol.convert.zstd_level, "zstd level (1..22)")
      ->check(CLI::Range(1, 22))
      ->capture_default_str();
  v->add_option("--levels", vol.convert.max_levels, "At most this many LOD levels (default: down to one brick)");
  v->add_option("--tile-rows", vol.convert.tile_rows,
                "Read each 32-slice slab in bands of N brick rows (32 N voxel rows), so memory is bounded by a "
                "band, not by the slice size (default: only when whole slabs would not fit in half the memory)")
      ->check(CLI::PositiveNumber);
  v->add_option("--tile-columns", vol.convert.tile_columns,
                "Read bands in tiles of N brick columns (64 N voxels), so memory is bounded by a tile, not by the "
                "row length (default: only when one brick row of the full width exceeds the band size)")
      ->check(CLI::PositiveNumber);
  v->add_option("--directory", f.directory,
                "Brick directories: dense (one entry per brick), paged (only the 16x16x16-brick pages that hold "
                "more than the background), or auto: whichever is smaller per level")
      ->check(CLI::IsMember({"auto", "dense", "paged"}))
      ->capture_default_str();
  v->add_option("--threads", vol.threads,
                "Worker threads (default: all cores; 1: one core, the input read inline, "
                "else a reader thread beside them); output is identical for any value");
  v->add_flag("-q,--quiet", vol.quiet, "No progress bar and no summary");
  v->add_option("--summary-json", vol.summary_json, "Also write the summary as JSON to this file");
  v->add_flag("--profile", vol.profile,
              "Print the time per stage (read, map, cut, classify, compress, checksum, lod, "
              "write) and which stage bounds the run; also in --summary-json");

  return v;
}

// Throws CLI::ValidationError naming the flag.
void finish_volume_flags(VolumeCommand& vol, const VolumeFlags& f) {
  if (!f.dims.empty()) vol.reader.raw_dims = parse_dims(f.dims);
  if (!f.dtype.empty()) {
    auto t = dtype_from_name(f.dtype);
    if (!t || *t == DType::kF16) throw CLI::ValidationError("--dtype", "unknown type '" + f.dtype + "'");
    vol.reader.raw_dtype = *t;
  }
  for (auto [text, flag, out, positive] : {std::tuple{&f.spacing, "--spacing", &vol.reader.geometry.spacing, true},
                                           std::tuple{&f.origin, "--origin", &vol.reader.geometry.origin, false}}) {
    if (text->empty()) continue;
    auto t = parse_triple(*text, flag, positive);
    if (!t) throw CLI::ValidationError(flag, t.status().message().substr(std::strlen(flag) + 1));
    *out = *t;
  }
  vol.reader.geometry.units = f.units;
  vol.reader.raw_big_endian = f.endian == "big";
  vol.convert.lod_filter = f.lod == "max" ? sok::LodFilter::kMax : sok::LodFilter::kMean;
  vol.convert.codec = f.codec == "none" ? sok::Codec::kNone : sok::Codec::kZstd;
  vol.convert.directory = f.directory == "dense"   ? DirectoryLayout::kDense
                          : f.directory == "paged" ? DirectoryLayout::kPaged
                                                   : DirectoryLayout::kAuto;
}

}  // namespace

int main(int argc, char** argv) {
  // Under mpirun / srun every rank runs this; MPI starts only then (tools/process_group.h).
  std::unique_ptr<ProcessGroup> group = join_process_group(&argc, &argv);
  CLI::App app{"sokudo: convert volumes and meshes larger than memory into streamable .sok archives"};
  app.set_version_flag("--version", std::string("sokudo ") + SOKUDO_VERSION + " (archive format " +
                                        std::to_string(sok::kVersionMajor) + "." + std::to_string(sok::kVersionMinor) +
                                        ")");
  app.require_subcommand(1);

  VolumeCommand vol;
  VolumeFlags vflags;
  auto* v = add_volume_subcommand(app, vol, vflags);

  InfoCommand info;
  auto* i = app.add_subcommand("info", "Describe an archive");
  i->add_option("archive", info.archive, "Archive (.sok)")->required();
  i->add_flag("--json", info.json, "Print JSON");

  VerifyCommand ver;
  auto* vf = app.add_subcommand("verify", "Check every checksum and decode every brick; exit 3 listing damage");
  vf->add_option("archive", ver.archive, "Archive (.sok)")->required();
  vf->add_flag("-q,--quiet", ver.quiet, "Print nothing when clean");

  ExtractCommand ex;
  std::string region;
  auto* e =
      app.add_subcommand("extract", "Write an object back: volumes to .raw/.nii/.nii.gz/.vdb, meshes to .ply/.obj");
  e->add_option("archive", ex.archive, "Archive (.sok)")->required();
  e->add_option("-o,--output", ex.output, "Output file; its extension picks the format")->required();
  e->add_option("--object", ex.object, "Object name (default: the only one of the kind)");
  e->add_option("--level", ex.level, "LOD level")->capture_default_str();
  e->add_option("--time", ex.time, "Time step (default: all for .nii and .raw, 0 for .vdb)");
  e->add_option("--region", region, "x0,y0,z0,x1,y1,z1 in level voxels, half-open");

  MeshCommand mesh;
  add_mesh_subcommand(app, mesh);

  ExportCommand xp;
  auto* xs = app.add_subcommand("export", "Write a volume as OME-Zarr: v0.5 (Zarr v3, sharded) or v0.4 (Zarr v2)");
  xs->add_option("archive", xp.archive, "Archive (.sok)")->required();
  xs->add_option("-o,--output", xp.output, "Output directory (.ome.zarr)")->required();
  xs->add_option("--object", xp.object, "Volume object (default: the only one)");
  xs->add_option("--zarr", xp.zarr, "Zarr version: 3 (OME-NGFF 0.5, sharded) or 2 (0.4, a file per brick)")
      ->check(CLI::IsMember({2, 3}))
      ->capture_default_str();
  xs->add_option("--shard", xp.shard, "v3 shard shape ZxYxX in voxels, multiples of 32x32x64 (default 256x256x512)");
  xs->add_option("--zstd-level", xp.zstd_level, "zstd level of chunks that must be encoded")->capture_default_str();
  xs->add_option("--threads", xp.threads, "Worker threads (0: all cores)")->capture_default_str();
  xs->add_flag("--force", xp.force, "Replace an existing output");
  xs->add_flag("--no-verify", xp.no_verify,
               "Copy payloads without checking their checksums (as cp would; default: check every one)");
  xs->add_flag("--pack", xp.pack,
               "v3: pack chunks tightly in shards (default: copied payloads start on 4 KiB, as in the archive)");
  xs->add_flag("--no-bdv-xml", xp.no_bdv, "Do not write the BigDataViewer XML sidecar (--zarr 2)");
  xs->add_flag("-q,--quiet", xp.quiet, "Print nothing on success");

  ServeCommand sv;
  auto* ss = app.add_subcommand("serve", "Serve a volume as an OME-Zarr 0.5 store over HTTP (read-only)");
  ss->add_option("archive", sv.archive, "Archive (.sok)")->required();
  ss->add_option("--object", sv.object, "Volume object (default: the only one)");
  ss->add_option("--port", sv.port, "TCP port (0: any free one, printed)")->capture_default_str();
  ss->add_option("--bind", sv.bind, "IPv4 address to listen on")->capture_default_str();
  ss->add_option("--threads", sv.threads, "Request threads")->capture_default_str()->check(CLI::Range(1u, 64u));
  ss->add_option("--max-connections", sv.max_connections, "Connections served at once")
      ->capture_default_str()
      ->check(CLI::Range(1u, 4096u));
  ss->add_option("--cache-mib", sv.cache_mib, "Memory for laid-out shards (encoded chunks and indexes)")
      ->capture_default_str()
      ->check(CLI::Range(1u, 1u << 20));

  try {
    app.parse(argc, argv);
    finish_volume_flags(vol, vflags);
    if (!region.empty()) {
      std::array<uint64_t, 6> r{};
      size_t n = 0, pos = 0;
      while (n < 6) {
        const size_t comma = region.find(',', pos);
        const std::string part = region.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        if (part.empty() || part.find_first_not_of("0123456789") != std::string::npos) break;
        const auto value = parse_u64(part);
        if (!value) break;
        r[n++] = *value;
        if (comma == std::string::npos) break;
        pos = comma + 1;
      }
      if (n != 6) throw CLI::ValidationError("--region", "expects x0,y0,z0,x1,y1,z1");
      ex.region = r;
    }
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? kExitOk : kExitUsage;
  }
  vol.group = group.get();
  if (*v) return run_volume(vol);
  if (*i) return run_info(info);
  if (*vf) return run_verify(ver);
  if (*e) return run_extract(ex);
  if (*xs) return run_export(xp);
  if (*ss) return run_serve(sv);
  if (mesh_subcommand_parsed(app)) return run_mesh(mesh);
  return kExitUsage;
}
