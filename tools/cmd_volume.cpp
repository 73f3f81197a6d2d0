// sokudo volume: one or more input volumes -> one .sok archive.
#include <signal.h>

#include <tbb/global_control.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>

#include "formats/archive_copy.h"
#include "formats/archive_reader.h"
#include "formats/archive_writer.h"
#include "tools/commands.h"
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

std::string stem_of(const std::string& path) {
  std::string base = path.substr(path.find_last_of('/') + 1);
  for (const char* ext : {".nii.gz", ".ply.gz"}) {
    const std::string e = ext;
    if (base.size() > e.size() && base.compare(base.size() - e.size(), e.size(), e) == 0) return base.substr(0, base.size() - e.size());
  }
  const auto dot = base.find_last_of('.');
  if (dot != std::string::npos && dot > 0) base = base.substr(0, dot);
  if (base.empty()) base = "volume";
  return base.substr(0, 63);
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
  std::printf("  values      source %s, stored %s (physical = stored * %.9g + %.9g), range [%.6g, %.6g]\n",
              dtype_name(s.source_dtype), dtype_name(s.stored_dtype), s.scale, s.offset, s.value_min, s.value_max);
  std::printf("  error       max |extracted - source| = %.6g%s", s.error_bound, s.error_bound == 0 ? " (lossless)" : "");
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
}

nlohmann::ordered_json summary_json(const VolumeConvertSummary& s) {
  nlohmann::ordered_json j;
  j["name"] = s.object_name;
  j["input"] = s.input_description;
  j["reader"] = s.reader;
  j["dims"] = s.dims;
  j["timesteps"] = s.timesteps;
  j["levels"] = s.levels;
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
    levels.push_back({{"total", l.total}, {"empty", l.empty}, {"constant", l.constant}, {"stored", l.stored},
                      {"bytes_stored", l.stored_bytes}});
  }
  j["per_level"] = levels;
  j["input_bytes"] = s.input_bytes;
  j["payload_bytes"] = s.payload_bytes;
  j["buffer_bytes_peak"] = s.peak_buffer_bytes;
  j["seconds"] = s.seconds;
  return j;
}

}  // namespace

int run_volume(VolumeCommand& cmd) {
  signal(SIGXFSZ, SIG_IGN);  // a file-size limit must surface as EFBIG, not kill us mid-write
  auto& o = cmd.convert;
  // --store / --window
  if (cmd.store == "native") o.store = StoreMode::kNative;
  else if (cmd.store == "u8") o.store = StoreMode::kU8;
  else if (cmd.store == "u16") o.store = StoreMode::kU16;
  else if (cmd.store == "f16") o.store = StoreMode::kF16;
  else if (cmd.store == "f32") o.store = StoreMode::kF32;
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
    if (!w) { print_error(w.status()); return kExitUsage; }
    if (!((*w)[1] > (*w)[0])) { print_error(error(ErrorCode::kInvalidArgument, "--window: HI must be greater than LO")); return kExitUsage; }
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
    if (!b) { print_error(b.status()); return kExitUsage; }
    o.empty = VolumeConvertOptions::Empty::kBand;
    o.empty_lo = (*b)[0];
    o.empty_hi = (*b)[1];
  } else if (!cmd.empty.empty()) {
    if (cmd.empty == "auto") o.empty = VolumeConvertOptions::Empty::kAuto;
    else if (cmd.empty != "none") {
      print_error(error(ErrorCode::kInvalidArgument, "--empty takes auto or none"));
      return kExitUsage;
    }
  }
  std::unique_ptr<tbb::global_control> threads;
  if (cmd.threads > 0) threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(cmd.threads));

  // Group the inputs: several TIFF files (or a directory / glob) form one stack; every other
  // input is its own object.
  std::vector<std::vector<std::string>> groups;
  bool all_tiff = cmd.inputs.size() > 1;
  for (const auto& p : cmd.inputs) all_tiff = all_tiff && is_tiff_name(p);
  if (all_tiff) groups.push_back(cmd.inputs);
  else for (const auto& p : cmd.inputs) groups.push_back({p});
  if (!cmd.name.empty() && groups.size() > 1) {
    print_error(error(ErrorCode::kInvalidArgument, "--name needs a single input volume"));
    return kExitUsage;
  }

  // Open every input before creating anything, so a bad input fails fast.
  std::vector<std::unique_ptr<VolumeReader>> readers;
  for (const auto& g : groups) {
    auto r = open_volume(g, cmd.reader);
    if (!r) { print_error(r.status()); return exit_code_for(r.status(), false); }
    readers.push_back(std::move(*r));
  }

  std::unique_ptr<Archive> previous;
  if (cmd.append) {
    auto a = Archive::open(cmd.output);
    if (!a) { print_error(a.status()); return exit_code_for(a.status(), false); }
    previous = std::move(*a);
  }
  auto w = ArchiveWriter::create(cmd.output);
  if (!w) { print_error(w.status()); return exit_code_for(w.status(), true); }
  ArchiveWriter& writer = **w;
  if (previous) {
    Status s = copy_archive_objects(*previous, writer);
    if (!s.is_ok()) { print_error(s); return exit_code_for(s, true); }
  }

  const auto t0 = std::chrono::steady_clock::now();
  uint64_t input_bytes = 0;
  nlohmann::ordered_json objects = nlohmann::ordered_json::array();
  for (size_t i = 0; i < readers.size(); ++i) {
    auto& r = *readers[i];
    VolumeConvertOptions opt = o;
    opt.object_name = !cmd.name.empty() ? cmd.name : (readers.size() == 1 && !previous ? std::string("volume") : stem_of(groups[i][0]));
    if (previous && previous->find_object(opt.object_name)) opt.object_name += "_" + std::to_string(previous->object_count());
    ProgressBar bar("converting " + opt.object_name, dtype_size(r.info().dtype), !cmd.quiet);
    opt.progress = [&](uint64_t d, uint64_t t) { bar.update(d, t); };
    opt.note = [&](const std::string& s) {
      if (!cmd.quiet) std::fprintf(stderr, "sokudo: %s\n", s.c_str());
    };
    auto sum = convert_volume(r, opt, writer);
    bar.finish();
    if (!sum) { print_error(sum.status()); return exit_code_for(sum.status(), sum.status().code() == ErrorCode::kIo); }
    input_bytes += sum->input_bytes;
    objects.push_back(summary_json(*sum));
    if (!cmd.quiet) print_summary(*sum, groups[i].size() == 1 ? groups[i][0] : groups[i][0] + " (+" + std::to_string(groups[i].size() - 1) + " files)");
  }
  Status s = writer.publish();
  if (!s.is_ok()) { print_error(s); return kExitOutput; }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!cmd.quiet) {
    std::printf("archive %s: %s, %.2f s, %s/s of input, peak memory %s\n", cmd.output.c_str(),
                human_bytes(double(writer.bytes_written())).c_str(), secs,
                human_bytes(secs > 0 ? double(input_bytes) / secs : 0).c_str(), human_bytes(double(peak_rss_bytes())).c_str());
  }
  if (!cmd.summary_json.empty()) {
    nlohmann::ordered_json j;
    j["archive"] = cmd.output;
    j["archive_bytes"] = writer.bytes_written();
    j["seconds"] = secs;
    j["input_bytes"] = input_bytes;
    j["peak_rss_bytes"] = peak_rss_bytes();
    j["objects"] = objects;
    std::ofstream f(cmd.summary_json);
    f << j.dump(2) << "\n";
    if (!f) {
      print_error(error(ErrorCode::kIo, cmd.summary_json + ": cannot write the summary"));
      return kExitOutput;
    }
  }
  return kExitOk;
}

}  // namespace sokudo
