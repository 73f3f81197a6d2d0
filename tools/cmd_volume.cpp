// sokudo volume: one or more input volumes -> one .sok archive.
#include <signal.h>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <set>

#include "formats/archive/archive_copy.h"
#include "formats/archive/archive_reader.h"
#include "formats/archive/archive_writer.h"
#include "formats/archive/file_name.h"
#include "tools/archive_verify.h"
#include "tools/commands.h"
#include "tools/distributed_converter.h"
#include "tools/progress.h"

namespace sokudo {

namespace {

Result<std::array<double, 2>> parse_pair(const std::string& s, const char* flag) {
  const auto colon = s.find(':');
  char* end = nullptr;
  if (colon != std::string::npos) {
    const std::string a = s.substr(0, colon), b = s.substr(colon + 1);
    const double lo = std::strtod(a.c_str(), &end);
    if (end != a.c_str() + a.size() || a.empty()) goto bad;
    const double hi = std::strtod(b.c_str(), &end);
    if (end != b.c_str() + b.size() || b.empty()) goto bad;
    if (!(hi >= lo)) return error(ErrorCode::kInvalidArgument, std::string(flag) + " " + s + ": HI must be >= LO");
    return std::array<double, 2>{lo, hi};
  }
bad:
  return error(ErrorCode::kInvalidArgument, std::string(flag) + " expects LO:HI, got '" + s + "'");
}

bool is_tiff_name(const std::string& p) {
  std::string l = p;
  for (auto& c : l) c = char(std::tolower(static_cast<unsigned char>(c)));
  return l.ends_with(".tif") || l.ends_with(".tiff");
}

void print_summary(const VolumeConvertSummary& s, const std::string& input) {
  std::printf("volume '%s' <- %s\n", s.object_name.c_str(), input.c_str());
  std::printf("  input       %s (%s)\n", s.input_description.c_str(), s.reader.c_str());
  std::printf("  dims        %llu x %llu x %llu, %u time step%s, %u level%s\n", (unsigned long long)s.dims[0],
              (unsigned long long)s.dims[1], (unsigned long long)s.dims[2], s.timesteps, s.timesteps == 1 ? "" : "s",
              s.levels, s.levels == 1 ? "" : "s");
  std::printf("  geometry    spacing %s, origin %.6g, %.6g, %.6g; %s\n", describe_spacing(s.spacing, s.units).c_str(),
              s.origin[0], s.origin[1], s.origin[2],
              s.geometry_from.empty() ? "the input carries none" : ("from " + s.geometry_from).c_str());
  std::printf("  values      source %s, stored %s (physical = stored * %.9g + %.9g), range [%.6g, %.6g]\n",
              dtype_name(s.source_dtype), dtype_name(s.stored_dtype), s.scale, s.offset, s.value_min, s.value_max);
  std::printf("  error       max |extracted - source| = %.6g%s", s.error_bound,
              s.error_bound == 0 ? " (lossless)" : "");
  if (s.step_error > 0) std::printf(", half step %.6g", s.step_error);
  std::printf("\n");
  if (s.clamped || s.nonfinite) {
    std::printf("  outliers    %llu clamped to the window, %llu NaN/Inf\n", (unsigned long long)s.clamped,
                (unsigned long long)s.nonfinite);
  }
  std::printf("  bricks      level   total   empty  constant  stored  payload\n");
  for (size_t l = 0; l < s.per_level.size(); ++l) {
    const auto& L = s.per_level[l];
    std::printf("              %5zu %7llu %7llu %9llu %7llu  %s\n", l, (unsigned long long)L.total,
                (unsigned long long)L.empty, (unsigned long long)L.constant, (unsigned long long)L.stored,
                human_bytes(double(L.stored_bytes)).c_str());
  }
  if (s.tile_rows) {
    std::printf("  bands       slabs read in bands of %llu brick rows (%llu voxel rows)",
                (unsigned long long)s.tile_rows, (unsigned long long)(s.tile_rows * sok::kBrickY));
    if (s.tile_columns * sok::kBrickX < s.dims[0]) {
      std::printf(", tiles of %llu brick columns (%llu voxels)", (unsigned long long)s.tile_columns,
                  (unsigned long long)(s.tile_columns * sok::kBrickX));
    }
    std::printf("; buffers peak %s\n", human_bytes(double(s.peak_buffer_bytes)).c_str());
  }
  std::printf("  directory   %s in %llu of %llu levels x steps paged", human_bytes(double(s.directory_bytes)).c_str(),
              (unsigned long long)s.paged_directories, (unsigned long long)(s.per_level.size() * s.timesteps));
  if (s.zero_tiles) {
    std::printf("; %llu tiles (%.3g voxels) known zero, not read", (unsigned long long)s.zero_tiles,
                double(s.zero_voxels));
  }
  std::printf("\n");
  if (s.timesteps > 1) {
    std::printf("  time steps  %llu stored bricks repeat the previous step's payload: written once, %s saved\n",
                (unsigned long long)s.shared_bricks, human_bytes(double(s.shared_bytes)).c_str());
  }
}

}  // namespace

nlohmann::ordered_json summary_json(const VolumeConvertSummary& s) {
  nlohmann::ordered_json j;
  j["name"] = s.object_name;
  j["input"] = s.input_description;
  j["reader"] = s.reader;
  j["dims"] = s.dims;
  j["timesteps"] = s.timesteps;
  j["levels"] = s.levels;
  j["spacing"] = s.spacing;
  j["origin"] = s.origin;
  j["units"] = s.units;
  j["geometry_from"] = s.geometry_from;
  j["source_dtype"] = dtype_name(s.source_dtype);
  j["stored_dtype"] = dtype_name(s.stored_dtype);
  j["scale"] = s.scale;
  j["offset"] = s.offset;
  j["error_bound"] = s.error_bound;
  if (s.window) j["window"] = *s.window;
  if (s.auto_threshold) j["empty_threshold"] = *s.auto_threshold;
  j["nonfinite"] = s.nonfinite;
  j["clamped"] = s.clamped;
  nlohmann::ordered_json levels = nlohmann::ordered_json::array();
  for (const auto& l : s.per_level) {
    levels.push_back({{"total", l.total},
                      {"empty", l.empty},
                      {"constant", l.constant},
                      {"stored", l.stored},
                      {"bytes_stored", l.stored_bytes}});
  }
  j["per_level"] = levels;
  j["input_bytes"] = s.input_bytes;
  j["payload_bytes"] = s.payload_bytes;
  j["shared_bricks"] = s.shared_bricks;
  j["shared_bytes"] = s.shared_bytes;
  j["buffer_bytes_peak"] = s.peak_buffer_bytes;
  j["tile_rows"] = s.tile_rows;
  j["tile_columns"] = s.tile_columns;
  j["directory_bytes"] = s.directory_bytes;
  j["paged_directories"] = s.paged_directories;
  j["zero_tiles"] = s.zero_tiles;
  j["zero_voxels"] = s.zero_voxels;
  j["bytes_read_per_process"] = s.bytes_read_per_process;
  j["seconds"] = s.seconds;
  j["map_kernel"] = s.map_kernel;
  nlohmann::ordered_json stages;
  for (size_t i = 0; i < kStageCount; ++i) stages[stage_name(Stage(i))] = s.stage_seconds[i];
  j["stage_thread_seconds"] = stages;
  j["bounded_by"] = stage_name(bounding_stage(s.stage_seconds, unsigned(tbb::this_task_arena::max_concurrency())));
  return j;
}

// --profile: thread-seconds per stage, their share, and the stage that bounds the run.
void print_profile(const VolumeConvertSummary& s) {
  double all = 0;
  for (double v : s.stage_seconds) all += v;
  const unsigned threads = unsigned(tbb::this_task_arena::max_concurrency());
  std::printf("  profile     %.3f s wall, %u worker threads + 1 reader; value mapping: %s kernel\n", s.seconds, threads,
              s.map_kernel.c_str());
  for (size_t i = 0; i < kStageCount; ++i) {
    std::printf("    %-9s %8.3f thread-s  %5.1f%%%s\n", stage_name(Stage(i)), s.stage_seconds[i],
                all > 0 ? 100 * s.stage_seconds[i] / all : 0.0, i == 0 ? "  (own thread; includes decoding)" : "");
  }
  std::printf("    bounded by: %s\n", stage_name(bounding_stage(s.stage_seconds, threads)));
}

// Opens every group's input; the first failure is printed (by `report`) and gives the exit code.
int open_readers(const VolumeCommand& cmd, const std::vector<std::vector<std::string>>& groups, bool report,
                 std::vector<std::unique_ptr<VolumeReader>>& readers) {
  for (const auto& g : groups) {
    auto r = open_volume(g, cmd.reader);
    if (!r) {
      if (report) print_error(r.status());
      return exit_code_for(r.status(), false);
    }
    if (report)
      for (const std::string& w : (*r)->info().warnings) std::fprintf(stderr, "sokudo: warning: %s\n", w.c_str());
    readers.push_back(std::move(*r));
  }
  return kExitOk;
}

// Process 0: the archive being appended to (--append) and the writer of the new one, with the
// previous objects copied in.
int open_output(const VolumeCommand& cmd, const std::string& output, std::unique_ptr<Archive>& previous,
                std::unique_ptr<ArchiveWriter>& writer) {
  if (cmd.append) {
    auto a = Archive::open(output);
    if (!a) {
      print_error(a.status());
      return exit_code_for(a.status(), false);
    }
    previous = std::move(*a);
  }
  auto w = ArchiveWriter::create(output);
  if (!w) {
    print_error(w.status());
    return exit_code_for(w.status(), true);
  }
  writer = std::move(*w);
  if (previous) {
    Status s = copy_archive_objects(*previous, *writer);
    if (!s.is_ok()) {
      print_error(s);
      return exit_code_for(s, true);
    }
  }
  return kExitOk;
}

// Process 0's string to every process (collective: every process calls it).
void share_string(ProcessGroup& group, std::string& s) {
  uint64_t n = s.size();
  group.broadcast(&n, sizeof n, 0);
  s.resize(size_t(n));
  group.broadcast(s.data(), size_t(n), 0);
}

// --summary-json: the run's figures and every object's summary.
int write_summary_json(const std::string& path, const std::string& output, const ArchiveWriter& writer, double secs,
                       uint64_t input_bytes, const ProcessGroup* group, const nlohmann::ordered_json& objects) {
  nlohmann::ordered_json j;
  j["archive"] = output;
  j["archive_bytes"] = writer.bytes_written();
  j["seconds"] = secs;
  j["input_bytes"] = input_bytes;
  j["peak_rss_bytes"] = peak_rss_bytes();
  j["processes"] = group ? group->size() : 1;
  j["objects"] = objects;
  std::ofstream f(path);
  f << j.dump(2) << "\n";
  return f ? kExitOk : kExitOutput;
}

// Converts `groups` (one object each) into the archive `output`. With a process group every
// process takes part in every object (tools/distributed_converter.h); process 0 owns the archive.
int convert_groups(const VolumeCommand& cmd, const VolumeConvertOptions& o,
                   const std::vector<std::vector<std::string>>& groups, const std::string& output, ProcessGroup* group,
                   bool quiet) {
  const int rank = group ? group->rank() : 0;
  const bool root = rank == 0;
  const bool talk = root && !quiet;
  // Every process ends with the same exit code: the worst one.
  auto finish = [&](int code) { return group ? group->all_max(code) : code; };
  auto agree = [&](int code) { return group ? group->all_max(code) : code; };

  // Open every input before creating anything, so a bad input fails fast.
  std::vector<std::unique_ptr<VolumeReader>> readers;
  int code = open_readers(cmd, groups, root || !group, readers);
  if ((code = agree(code)) != kExitOk) return finish(code);

  std::unique_ptr<Archive> previous;
  std::unique_ptr<ArchiveWriter> writer;
  std::string temp_path;
  if (root) code = open_output(cmd, output, previous, writer);
  if (writer) temp_path = writer->temp_path();
  if ((code = agree(code)) != kExitOk) return finish(code);
  if (group) share_string(*group, temp_path);

  const auto t0 = std::chrono::steady_clock::now();
  uint64_t input_bytes = 0;
  nlohmann::ordered_json objects = nlohmann::ordered_json::array();
  for (size_t i = 0; i < readers.size(); ++i) {
    auto& r = *readers[i];
    VolumeConvertOptions opt = o;
    opt.object_name = !cmd.name.empty() ? cmd.name
                                        : (readers.size() == 1 && !cmd.append ? std::string("volume")
                                                                              : file_stem(groups[i][0], "volume"));
    if (previous && previous->find_object(opt.object_name))
      opt.object_name += "_" + std::to_string(previous->object_count());
    ProgressBar bar("converting " + opt.object_name, dtype_size(r.info().dtype), talk);
    opt.progress = [&](uint64_t d, uint64_t t) { bar.update(d, t); };
    opt.note = [&](const std::string& s) {
      if (talk) std::fprintf(stderr, "sokudo: %s\n", s.c_str());
    };
    auto sum = group ? convert_volume_split(r, opt, *group, writer.get(), temp_path) : convert_volume(r, opt, *writer);
    bar.finish();
    if (!sum) {
      const bool other = sum.status().code() == ErrorCode::kAborted;
      if (!other || !group) {
        if (group) std::fprintf(stderr, "sokudo: process %d of %d:\n", rank, group->size());
        // Engine errors name the input by its description only: add the file.
        const std::string& msg = sum.status().message();
        print_error(msg.find(groups[i][0]) == std::string::npos ? error(sum.status().code(), groups[i][0] + ": " + msg)
                                                                : sum.status());
      }
      return finish(other ? kExitOutput : exit_code_for(sum.status(), sum.status().code() == ErrorCode::kIo));
    }
    input_bytes += sum->input_bytes;
    if (root) objects.push_back(summary_json(*sum));
    if (root && cmd.profile) print_profile(*sum);
    if (talk) {
      print_summary(*sum, groups[i].size() == 1
                              ? groups[i][0]
                              : groups[i][0] + " (+" + std::to_string(groups[i].size() - 1) + " files)");
      if (group) {
        std::printf("  processes   %d, input bytes read by each:", group->size());
        for (uint64_t b : sum->bytes_read_per_process) std::printf(" %llu", (unsigned long long)b);
        std::printf("\n");
      }
    }
  }
  if (root) {
    Status s = writer->publish();
    if (!s.is_ok()) {
      print_error(s);
      code = kExitOutput;
    }
  }
  if ((code = agree(code)) != kExitOk) return finish(code);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (talk) {
    std::printf("archive %s: %s, %.2f s, %s/s of input, peak memory %s\n", output.c_str(),
                human_bytes(double(writer->bytes_written())).c_str(), secs,
                human_bytes(secs > 0 ? double(input_bytes) / secs : 0).c_str(),
                human_bytes(double(peak_rss_bytes())).c_str());
  }
  if (root && !cmd.summary_json.empty() && output == cmd.output)
    code = write_summary_json(cmd.summary_json, output, *writer, secs, input_bytes, group, objects);
  if (code != kExitOk) print_error(error(ErrorCode::kIo, cmd.summary_json + ": cannot write the summary"));
  return finish(code);  // every process gets here
}

// Batch mode: every input (or TIFF directory) becomes DIR/<stem>.sok. Inputs are dealt to the
// parts of a job array (--part i/N: input k belongs to part k mod N), then to the processes of
// this part's group (round robin); each archive is converted by one process.
int run_batch(const VolumeCommand& cmd, const VolumeConvertOptions& o) {
  uint64_t part = 0, parts = 1;
  if (!cmd.part.empty()) {
    const auto slash = cmd.part.find('/');
    char* end = nullptr;
    bool ok = slash != std::string::npos;
    if (ok) {
      part = std::strtoull(cmd.part.c_str(), &end, 10);
      ok = end == cmd.part.c_str() + slash;
      parts = std::strtoull(cmd.part.c_str() + slash + 1, &end, 10);
      ok = ok && *end == 0 && slash + 1 < cmd.part.size() && parts >= 1 && part < parts;
    }
    if (!ok) {
      print_error(error(ErrorCode::kInvalidArgument, "--part expects I/N with 0 <= I < N, got '" + cmd.part + "'"));
      return kExitUsage;
    }
  }
  if (!cmd.name.empty()) {
    print_error(error(ErrorCode::kInvalidArgument, "--name needs a single input volume (not --output-dir)"));
    return kExitUsage;
  }
  ProcessGroup* g = cmd.group;
  const int rank = g ? g->rank() : 0, size = g ? g->size() : 1;
  std::vector<std::string> mine;
  for (size_t k = 0, n = 0; k < cmd.inputs.size(); ++k) {
    if (k % parts != part) continue;
    if (int(n++ % uint64_t(size)) == rank) mine.push_back(cmd.inputs[k]);
  }
  int worst = kExitOk;
  std::set<std::string> outputs;
  for (const auto& in : mine) {
    const std::string out = cmd.output_dir + "/" + file_stem(in, "volume") + ".sok";
    if (!outputs.insert(out).second) {
      print_error(error(ErrorCode::kInvalidArgument, in + ": another input of this process also maps to " + out));
      worst = std::max(worst, int(kExitUsage));
      continue;
    }
    if (cmd.resume) {
      auto a = Archive::open(out);
      if (a && verify_archive(**a).ok()) {
        if (!cmd.quiet) std::printf("%s: skipped, %s exists and verifies\n", in.c_str(), out.c_str());
        continue;
      }
    }
    const int code = convert_groups(cmd, o, {{in}}, out, nullptr, true);
    if (!cmd.quiet) std::printf("%s -> %s: %s\n", in.c_str(), out.c_str(), code == kExitOk ? "ok" : "FAILED");
    worst = std::max(worst, code);
  }
  return g ? g->all_max(worst) : worst;
}

int run_volume(VolumeCommand& cmd) {
  signal(SIGXFSZ, SIG_IGN);  // a file-size limit must surface as EFBIG, not kill us mid-write
  auto& o = cmd.convert;
  // --store / --window
  if (cmd.store == "native")
    o.store = StoreMode::kNative;
  else if (cmd.store == "u8")
    o.store = StoreMode::kU8;
  else if (cmd.store == "u16")
    o.store = StoreMode::kU16;
  else if (cmd.store == "f16")
    o.store = StoreMode::kF16;
  else if (cmd.store == "f32")
    o.store = StoreMode::kF32;
  else {
    print_error(error(ErrorCode::kInvalidArgument, "--store must be native, u8, u16, f16 or f32"));
    return kExitUsage;
  }
  const bool quantized = o.store == StoreMode::kU8 || o.store == StoreMode::kU16;
  if (!cmd.window.empty() && !quantized) {
    print_error(error(ErrorCode::kInvalidArgument, "--window applies only to --store u8 or u16"));
    return kExitUsage;
  }
  if (!cmd.window.empty() && cmd.window != "auto") {
    auto w = parse_pair(cmd.window, "--window");
    if (!w) {
      print_error(w.status());
      return kExitUsage;
    }
    if (!((*w)[1] > (*w)[0])) {
      print_error(error(ErrorCode::kInvalidArgument, "--window: HI must be greater than LO"));
      return kExitUsage;
    }
    o.window = *w;
  }
  // --empty-below / --empty-band / --empty auto
  int empty_flags = int(cmd.empty_below.has_value()) + int(!cmd.empty_band.empty()) + int(!cmd.empty.empty());
  if (empty_flags > 1) {
    print_error(error(ErrorCode::kInvalidArgument, "choose one of --empty-below, --empty-band and --empty"));
    return kExitUsage;
  }
  if (cmd.empty_below) {
    o.empty = VolumeConvertOptions::Empty::kBelow;
    o.empty_hi = *cmd.empty_below;
  } else if (!cmd.empty_band.empty()) {
    auto b = parse_pair(cmd.empty_band, "--empty-band");
    if (!b) {
      print_error(b.status());
      return kExitUsage;
    }
    o.empty = VolumeConvertOptions::Empty::kBand;
    o.empty_lo = (*b)[0];
    o.empty_hi = (*b)[1];
  } else if (!cmd.empty.empty()) {
    if (cmd.empty == "auto")
      o.empty = VolumeConvertOptions::Empty::kAuto;
    else if (cmd.empty != "none") {
      print_error(error(ErrorCode::kInvalidArgument, "--empty takes auto or none"));
      return kExitUsage;
    }
  }
  std::unique_ptr<tbb::global_control> threads;
  if (cmd.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(cmd.threads));

  if (!cmd.output_dir.empty()) return run_batch(cmd, o);
  if (cmd.output.empty()) {
    print_error(
        error(ErrorCode::kInvalidArgument, "give -o/--output (one archive) or --output-dir (one archive per input)"));
    return kExitUsage;
  }
  if (cmd.resume || !cmd.part.empty()) {
    print_error(error(ErrorCode::kInvalidArgument, "--resume and --part apply only with --output-dir"));
    return kExitUsage;
  }
  // Group the inputs: several TIFF files (or a directory / glob) form one stack; every other
  // input is its own object.
  std::vector<std::vector<std::string>> groups;
  bool all_tiff = cmd.inputs.size() > 1;
  for (const auto& p : cmd.inputs) all_tiff = all_tiff && is_tiff_name(p);
  if (all_tiff)
    groups.push_back(cmd.inputs);
  else
    for (const auto& p : cmd.inputs) groups.push_back({p});
  if (!cmd.name.empty() && groups.size() > 1) {
    print_error(error(ErrorCode::kInvalidArgument, "--name needs a single input volume"));
    return kExitUsage;
  }
  return convert_groups(cmd, o, groups, cmd.output, cmd.group, cmd.quiet);
}

}  // namespace sokudo
