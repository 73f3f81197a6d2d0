#include "tools/distributed_converter.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <set>
#include <unordered_map>

#include "formats/archive/atomic_file.h"
#include "formats/archive/file_io.h"
#include "tools/payload_sharing.h"
#include "tools/volume_engine.h"

namespace sokudo {

namespace {

constexpr uint64_t kAlign = sok::kPayloadAlignment;
uint64_t align_up(uint64_t v) { return (v + kAlign - 1) / kAlign * kAlign; }

Status io_error(const std::string& what, const std::string& path) {
  return error(ErrorCode::kIo, path + ": " + what + ": " + std::strerror(errno));
}

struct FillRecord {
  double sum;
  uint64_t count;
};

// A layer completed by this process.
struct LayerRecord {
  uint64_t global = 0;                   // index in the archive's layer order (time step, then schedule order)
  uint64_t spool_start = 0;              // aligned offset in the spool
  uint64_t size = 0;                     // bytes from the first payload's start to the last payload's end
  std::vector<sok::BrickEntry> entries;  // offsets relative to their holder's start until placed
  std::vector<uint64_t> holder;          // per entry: the layer holding its payload (itself, or an
                                         // earlier time step's layer whose payload it repeats)
  std::vector<FillRecord> fills;         // empty level-0 bricks, in brick order
};

class SpoolSink : public LayerSink {
 public:
  SpoolSink(int fd, const std::string& path, const LodSchedule& s, int fail_rank, int rank)
      : fd_(fd), path_(path), s_(s), inject_(fail_rank == rank) {
    position_.resize(s.levels());
    for (uint32_t k = 0; k < s.levels(); ++k) position_[k].resize(size_t(s.layers(k)));
    for (size_t i = 0; i < s.order().size(); ++i) position_[s.order()[i].level][size_t(s.order()[i].layer)] = i;
  }
  Status take(uint32_t t, LayerId id, uint64_t brick, BrickSlot& slot) override {
    if (inject_) return error(ErrorCode::kIo, path_ + ": failure injected by SOKUDO_TEST_FAIL_RANK");
    if (brick == 0) {
      layers.emplace_back();
      layers.back().global = uint64_t(t) * s_.order().size() + position_[id.level][size_t(id.layer)];
      layers.back().spool_start = align_up(end_);
      by_global_[layers.back().global] = layers.size() - 1;
    }
    LayerRecord& L = layers.back();
    uint64_t holder = L.global;
    if (slot.entry.state == uint8_t(sok::BrickState::kStored)) {
      auto shared = repeated(t, L, brick, slot);
      if (!shared) return shared.status();
      if (*shared) {
        holder = **shared;
      } else {
        const uint64_t rel = align_up(L.size);
        SOKUDO_TRY(pwrite_all(fd_, slot.payload.data(), slot.payload.size(), L.spool_start + rel, path_));
        L.size = rel + slot.payload.size();
        end_ = L.spool_start + L.size;
        slot.entry.offset = rel;
      }
    }
    L.entries.push_back(slot.entry);
    L.holder.push_back(holder);
    if (id.level == 0 && slot.entry.state == uint8_t(sok::BrickState::kEmpty)) {
      L.fills.push_back({slot.fill_sum, slot.fill_count});
    }
    return Status::ok();
  }
  std::vector<LayerRecord> layers;

 private:
  // When the stored brick repeats the same brick of time step t - 1 (tools/payload_sharing.h): the
  // layer holding that payload, with slot.entry.offset set relative to it.
  Result<std::optional<uint64_t>> repeated(uint32_t t, const LayerRecord& L, uint64_t brick, BrickSlot& slot) {
    if (t == 0) return std::optional<uint64_t>();
    const auto before = by_global_.find(L.global - s_.order().size());
    if (before == by_global_.end()) return std::optional<uint64_t>();
    const LayerRecord& P = layers[before->second];
    const sok::BrickEntry& prev = P.entries[size_t(brick)];
    const uint64_t holder = P.holder[size_t(brick)];
    const LayerRecord& H = layers[by_global_.at(holder)];
    auto same = repeats_payload(prev, H.spool_start + prev.offset, slot.entry, slot.payload,
                                [this](uint64_t at, void* dst, size_t n) { return pread_all(fd_, dst, n, at, path_); });
    if (!same) return same.status();
    if (!*same) return std::optional<uint64_t>();
    slot.entry.offset = prev.offset;
    return std::optional<uint64_t>(holder);
  }

  int fd_;
  std::string path_;
  const LodSchedule& s_;
  bool inject_;
  uint64_t end_ = 0;
  std::vector<std::vector<size_t>> position_;
  std::unordered_map<uint64_t, size_t> by_global_;  // layer order index -> position in `layers`
};

// Half layers between processes. Between two processes there is at most one message per
// (time step, level), so that pair names the message. After a failure, fail_remaining() sends an
// empty message for every half still owed and drains every half still due, so no process waits
// forever; every process then meets the others at the next agreement.
class GroupExchange : public HalfExchange {
 public:
  GroupExchange(ProcessGroup& g, const LodSchedule& s) : g_(g), s_(s) {}
  void send(uint32_t to, uint32_t t, LayerId child, const void* data, size_t bytes) override {
    g_.send(int(to), tag(t, child.level), data, bytes);
    sent_.insert({t, child.level});
  }
  Status receive(uint32_t from, uint32_t t, LayerId child, void* data, size_t bytes) override {
    received_.insert({t, child.level});
    const auto msg = g_.receive(int(from), tag(t, child.level));
    if (msg.size() != bytes) {
      return error(ErrorCode::kIo, "process " + std::to_string(from) + " of the conversion failed");
    }
    std::memcpy(data, msg.data(), bytes);
    return Status::ok();
  }
  void fail_remaining(uint32_t timesteps) {
    const uint32_t me = uint32_t(g_.rank());
    struct Due {
      uint32_t t, level, from;
    };
    std::vector<Due> due;
    for (uint32_t t = 0; t < timesteps; ++t)
      for (uint32_t k = 1; k < s_.levels(); ++k)
        for (uint64_t j = 0; j < s_.layers(k); ++j) {
          const uint32_t parent_owner = s_.owner(k, j);
          for (uint32_t h = 0; h < s_.child_count(k, j); ++h) {
            const uint32_t child_owner = s_.owner(k - 1, 2 * j + h);
            if (child_owner == me && parent_owner != me && !sent_.count({t, k - 1})) {
              g_.send(int(parent_owner), tag(t, k - 1), nullptr, 0);
              sent_.insert({t, k - 1});
            }
            if (parent_owner == me && child_owner != me && !received_.count({t, k - 1}))
              due.push_back({t, k - 1, child_owner});
          }
        }
    for (const Due& d : due) {
      if (received_.count({d.t, d.level})) continue;
      received_.insert({d.t, d.level});
      (void)g_.receive(int(d.from), tag(d.t, d.level));
    }
  }

 private:
  int tag(uint32_t t, uint32_t level) const {
    return int((uint64_t(t) * s_.levels() + level) % uint64_t(g_.max_tag() + 1));
  }
  ProcessGroup& g_;
  const LodSchedule& s_;
  std::set<std::pair<uint32_t, uint32_t>> sent_, received_;
};

template <typename T>
void append_bytes(std::vector<unsigned char>& out, const T* p, size_t n) {
  const auto* b = reinterpret_cast<const unsigned char*>(p);
  out.insert(out.end(), b, b + n * sizeof(T));
}

Status other_failed() {
  return error(ErrorCode::kAborted, "another process of the conversion failed; nothing was published");
}

// Chooses the mapping with the histogram pre-pass split over the processes: each scans the z range
// of its own level-0 layers and the ranges and bins are merged exactly. Collective: every process
// agrees on success (all_ok) before each merge, so a failed scan stops them all at the same call.
Status prepare_mapping(VolumeEngine& e, ProcessGroup& group, int rank, int size) {
  HistogramSplit split;
  split.merge_range = [&](bool ok, double& lo, double& hi) {
    if (!group.all_ok(ok)) return false;
    group.all_min(&lo, 1);
    group.all_max(&hi, 1);
    return true;
  };
  split.merge_bins = [&](bool ok, std::vector<uint64_t>& bins, uint64_t& total) {
    if (!group.all_ok(ok)) return false;
    group.all_sum(bins.data(), bins.size());
    group.all_sum(&total, 1);
    return true;
  };
  return e.prepare(uint32_t(size), [&](VolumeReader& r, const ValueMapping& m, uint64_t depth) {
    split.z_begin = e.schedule().first_layer(uint32_t(rank)) * sok::kBrickZ;
    split.z_end = e.schedule().first_layer(uint32_t(rank) + 1) * sok::kBrickZ;
    return scan_histogram(r, m, depth, &split);
  });
}

// Every layer's offset in the archive, the same on every process: the layer sizes are summed over
// the processes and laid out in the serial layer order from process 0's aligned end of the archive
// (broadcast). Sets base to that start and payload_end to the end of the last payload. Collective.
std::vector<uint64_t> layer_offsets(ProcessGroup& group, int rank, const SpoolSink& sink, uint64_t layers_total,
                                    const ArchiveWriter* writer, uint64_t& base, uint64_t& payload_end) {
  std::vector<uint64_t> sizes(size_t(layers_total), 0);
  for (const auto& L : sink.layers) sizes[size_t(L.global)] = L.size;
  group.all_sum(sizes.data(), sizes.size());
  base = rank == 0 ? align_up(writer->bytes_written()) : 0;
  group.broadcast(&base, sizeof base, 0);
  std::vector<uint64_t> offsets(sizes.size());
  uint64_t cursor = base;
  payload_end = 0;
  for (size_t i = 0; i < sizes.size(); ++i) {
    offsets[i] = cursor;
    if (sizes[i]) {
      payload_end = cursor + sizes[i];
      cursor += align_up(sizes[i]);
    }
  }
  return offsets;
}

// Copies this process's layers from the spool to their offsets in the shared temporary file and
// syncs it. Not collective: the ranges of the processes are disjoint, so they all write at once.
Status copy_layers(int spool, const SpoolSink& sink, const std::vector<uint64_t>& offsets,
                   const std::string& temp_path) {
  Status st;
  const int out = ::open(temp_path.c_str(), O_WRONLY | O_CLOEXEC);
  if (out < 0) st = io_error("cannot open the shared temporary file", temp_path);
  for (const auto& L : sink.layers) {
    if (!st.is_ok()) break;
    if (L.size) st = copy_range(spool, L.spool_start, out, offsets[size_t(L.global)], L.size, temp_path);
  }
  if (out >= 0) {
    if (st.is_ok() && ::fsync(out) != 0) st = io_error("fsync failed", temp_path);
    ::close(out);
  }
  return st;
}

// What process 0 gathers from every process, indexed by process (empty elsewhere).
struct Gathered {
  std::vector<std::vector<unsigned char>> entries, fills, stats, counters;
};

// Sorts this process's layers into serial order, moves their stored entries to archive offsets,
// and gathers every process's entries, fills, mapping statistics and counters on process 0.
// Collective: four gathers, in this order, on every process.
Gathered gather_tables(ProcessGroup& group, SpoolSink& sink, const std::vector<uint64_t>& offsets,
                       const VolumeEngine& e, const VolumeReader& reader) {
  std::sort(sink.layers.begin(), sink.layers.end(),
            [](const LayerRecord& a, const LayerRecord& b) { return a.global < b.global; });
  std::vector<unsigned char> entries, fills, stats;
  for (auto& L : sink.layers) {
    for (size_t j = 0; j < L.entries.size(); ++j)
      if (L.entries[j].state == uint8_t(sok::BrickState::kStored)) L.entries[j].offset += offsets[size_t(L.holder[j])];
    append_bytes(entries, L.entries.data(), L.entries.size());
    append_bytes(fills, L.fills.data(), L.fills.size());
  }
  append_bytes(stats, e.stats_per_timestep().data(), e.stats_per_timestep().size());
  const uint64_t mine[2] = {reader.bytes_read(), e.peak_buffer_bytes()};
  Gathered got;
  got.entries = group.gather(entries.data(), entries.size(), 0);
  got.fills = group.gather(fills.data(), fills.size(), 0);
  got.stats = group.gather(stats.data(), stats.size(), 0);
  got.counters = group.gather(mine, sizeof mine, 0);
  return got;
}

// On process 0: copies the gathered entries into the directories, layer by layer in serial order
// (each layer from the process that owns it), and sums the fills of empty level-0 bricks in that
// order, so the floating-point sum is the serial one.
Status merge_directories(const LodSchedule& S, uint64_t layers_total, int size, const Gathered& got,
                         std::vector<DirectoryBuilder>& dirs, double& fill_sum, uint64_t& fill_count) {
  std::vector<size_t> entry_pos(size_t(size), 0), fill_pos(size_t(size), 0);
  for (uint64_t g = 0; g < layers_total; ++g) {
    const uint32_t t = uint32_t(g / S.order().size());
    const LayerId id = S.order()[size_t(g % S.order().size())];
    const uint32_t p = S.owner(id.level, id.layer);
    const uint64_t n = S.bricks_per_layer(id.level);
    const auto& src = got.entries[p];
    if ((entry_pos[p] + n) * sizeof(sok::BrickEntry) > src.size()) {
      return error(ErrorCode::kInternal, "process " + std::to_string(p) + " sent too few directory entries");
    }
    auto& dir = dirs[size_t(t) * S.levels() + id.level];
    const unsigned char* at = src.data() + entry_pos[p] * sizeof(sok::BrickEntry);
    std::vector<uint8_t> states(static_cast<size_t>(n));
    for (uint64_t b = 0; b < n; ++b) {
      sok::BrickEntry e;
      std::memcpy(&e, at + b * sizeof e, sizeof e);
      states[size_t(b)] = e.state;
      dir.set(id.layer * n + b, e);
    }
    entry_pos[p] += size_t(n);
    if (id.level != 0) continue;
    for (uint64_t b = 0; b < n; ++b) {
      if (states[size_t(b)] != uint8_t(sok::BrickState::kEmpty)) continue;
      FillRecord f;
      std::memcpy(&f, got.fills[p].data() + fill_pos[p]++ * sizeof(FillRecord), sizeof f);
      fill_sum += f.sum;
      fill_count += f.count;
    }
  }
  return Status::ok();
}

// On process 0: mapping statistics merged in serial order: time step, then z (process) order.
MappingStats merge_stats(const Gathered& got, uint32_t T, int size) {
  MappingStats m;
  for (uint32_t t = 0; t < T; ++t)
    for (int p = 0; p < size; ++p) {
      MappingStats s;
      std::memcpy(&s, got.stats[size_t(p)].data() + t * sizeof(MappingStats), sizeof s);
      m.merge(s);
    }
  return m;
}

// On process 0: merges what was gathered, adds the per-process counters to the summary, reserves
// the payload range the processes wrote (it must start at base) and writes the tables.
Status write_tables_on_root(VolumeEngine& e, ArchiveWriter& writer, uint32_t T, uint64_t layers_total, int size,
                            const Gathered& got, uint64_t base, uint64_t payload_end) {
  auto dirs = e.empty_directories();
  double fill_sum = 0;
  uint64_t fill_count = 0;
  Status st = merge_directories(e.schedule(), layers_total, size, got, dirs, fill_sum, fill_count);
  const MappingStats m = merge_stats(got, T, size);
  for (int p = 0; p < size && st.is_ok(); ++p) {
    uint64_t c[2];
    std::memcpy(c, got.counters[size_t(p)].data(), sizeof c);
    e.summary().bytes_read_per_process.push_back(c[0]);
    e.summary().peak_buffer_bytes = std::max(e.summary().peak_buffer_bytes, c[1]);
  }
  if (st.is_ok() && payload_end > base) {
    auto r = writer.reserve_payload(payload_end - base);
    if (!r)
      st = r.status();
    else
      assert(*r == base);
  }
  if (st.is_ok()) st = e.write_tables(writer, dirs, m, fill_sum, fill_count);
  return st;
}

}  // namespace

// Every process makes the same collective calls in the same order, also when one fails: each step
// ends with an agreement (all_ok) after which every process returns, or none does.
Result<VolumeConvertSummary> convert_volume_split(VolumeReader& reader, const VolumeConvertOptions& options,
                                                  ProcessGroup& group, ArchiveWriter* writer,
                                                  const std::string& temp_path) {
  const int rank = group.rank(), size = group.size();
  assert((rank == 0) == (writer != nullptr));
  const char* fail_env = std::getenv("SOKUDO_TEST_FAIL_RANK");
  const int fail_rank = fail_env && *fail_env ? std::atoi(fail_env) : -1;
  const uint32_t T = reader.info().timesteps;

  // 1. Mapping, with the pre-pass split over the processes.
  VolumeEngine e(reader, options);
  Status st = prepare_mapping(e, group, rank, size);
  if (!group.all_ok(st.is_ok())) return st.is_ok() ? other_failed() : st;
  const LodSchedule& S = e.schedule();

  // 2. This process's layers, payloads into the spool.
  int spool = -1;
  if (auto fd = open_scratch_file(temp_path, "the payload spool"))
    spool = *fd;
  else
    st = fd.status();
  struct SpoolCloser {
    int& fd;
    ~SpoolCloser() {
      if (fd >= 0) ::close(fd);
    }
  } spool_closer{spool};
  SpoolSink sink(spool, temp_path + " (spool)", S, fail_rank, rank);
  GroupExchange exchange(group, S);
  for (uint32_t t = 0; t < T && st.is_ok(); ++t) st = e.run_timestep(t, uint32_t(rank), sink, &exchange);
  if (!st.is_ok()) exchange.fail_remaining(T);
  group.finish_sends();
  if (!group.all_ok(st.is_ok())) return st.is_ok() ? other_failed() : st;

  // 3. Offsets: replay the serial layer order over the summed layer sizes.
  const uint64_t layers_total = uint64_t(T) * S.order().size();
  uint64_t base = 0, payload_end = 0;
  const std::vector<uint64_t> offsets = layer_offsets(group, rank, sink, layers_total, writer, base, payload_end);
  st = copy_layers(spool, sink, offsets, temp_path);
  if (!group.all_ok(st.is_ok())) return st.is_ok() ? other_failed() : st;

  // 4. Gather directories, fills and statistics on process 0, in serial order.
  const Gathered got = gather_tables(group, sink, offsets, e, reader);
  if (rank == 0) st = write_tables_on_root(e, *writer, T, layers_total, size, got, base, payload_end);
  if (!group.all_ok(st.is_ok())) return st.is_ok() ? other_failed() : st;
  if (rank != 0) {
    e.summary().bytes_read_per_process = {reader.bytes_read()};
    e.summary().input_bytes =
        reader.info().dims[0] * reader.info().dims[1] * reader.info().dims[2] * T * dtype_size(reader.info().dtype);
  }
  return e.summary();
}

}  // namespace sokudo
