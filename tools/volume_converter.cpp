#include "tools/volume_converter.h"

#include <algorithm>
#include <utility>

#include "tools/payload_sharing.h"
#include "tools/volume_engine.h"

namespace sokudo {

namespace {

// The serial sink: payloads go to the archive as soon as they exist, in directory order; a payload
// that repeats the same brick's in the previous time step is not written again.
class WriterSink : public LayerSink {
 public:
  WriterSink(ArchiveWriter& w, const LodSchedule& s, std::vector<DirectoryBuilder>& dirs) : w_(w), s_(s), dirs_(dirs) {}
  Status take(uint32_t t, LayerId id, uint64_t brick, BrickSlot& slot) override {
    const uint64_t index = id.layer * s_.bricks_per_layer(id.level) + brick;
    if (slot.entry.state == uint8_t(sok::BrickState::kStored)) {
      const sok::BrickEntry prev = t > 0 ? dirs_[size_t(t - 1) * s_.levels() + id.level][index] : sok::BrickEntry{};
      auto repeats =
          t > 0 ? repeats_payload(prev, prev.offset, slot.entry, slot.payload,
                                  [this](uint64_t at, void* dst, size_t n) { return w_.read_back(at, dst, n); })
                : Result<bool>(false);
      if (!repeats) return repeats.status();
      if (*repeats) {
        slot.entry.offset = prev.offset;
      } else {
        auto off = w_.append_payload(slot.payload.data(), slot.payload.size());
        if (!off) return off.status();
        slot.entry.offset = *off;
      }
    }
    if (by_brick_ && id.level == 0)
      kept_.push_back({index, slot.fill_sum});
    else
      fill_sum += slot.fill_sum;
    fill_count += slot.fill_count;
    dirs_[size_t(t) * s_.levels() + id.level].set(index, slot.entry);
    return Status::ok();
  }
  // Bricks arriving out of directory order (bands of rows): the fill sums of level-0 bricks are
  // kept per brick and added in directory order at the end of each time step, the whole-slab
  // path's order. Bricks of bands never read (all zero) add their zero fill in that order too.
  void keep_fill_by_brick() { by_brick_ = true; }
  void end_timestep(const VolumeEngine& e, uint64_t zero_voxels);
  double fill_sum = 0;
  uint64_t fill_count = 0;

 private:
  ArchiveWriter& w_;
  const LodSchedule& s_;
  std::vector<DirectoryBuilder>& dirs_;
  bool by_brick_ = false;
  std::vector<std::pair<uint64_t, double>> kept_;  // (level-0 index, fill sum) of the bricks taken
};

void WriterSink::end_timestep(const VolumeEngine& e, uint64_t zero_voxels) {
  std::sort(kept_.begin(), kept_.end());
  const double per_brick_zero = e.zero_fill_sum(1);
  if (zero_voxels && per_brick_zero != 0) {  // every brick in order, the skipped ones included
    const PageGrid g = PageGrid::of(s_.level_dims(0));
    size_t k = 0;
    for (uint64_t i = 0; i < g.bricks(); ++i) {
      if (k < kept_.size() && kept_[k].first == i) {
        fill_sum += kept_[k++].second;
        continue;
      }
      uint64_t bx, by, bz;
      g.coords(i, bx, by, bz);
      const sok::BrickEntry a = g.absent_at(e.absent_entry(), bx, by, bz);
      fill_sum += e.zero_fill_sum(uint64_t(a.extent[0]) * a.extent[1] * a.extent[2]);
    }
  } else {
    for (const auto& [i, v] : kept_) fill_sum += v;
  }
  if (e.absent_entry().state == uint8_t(sok::BrickState::kEmpty)) fill_count += zero_voxels;
  kept_.clear();
}

}  // namespace

Result<VolumeConvertSummary> convert_volume(VolumeReader& reader, const VolumeConvertOptions& options,
                                            ArchiveWriter& writer) {
  VolumeEngine e(reader, options);
  SOKUDO_TRY(e.prepare(1, nullptr));
  auto dirs = e.empty_directories();
  WriterSink sink(writer, e.schedule(), dirs);
  if (e.tile_rows()) sink.keep_fill_by_brick();
  for (uint32_t t = 0; t < reader.info().timesteps; ++t) {
    const uint64_t zero_before = e.summary().zero_voxels;
    SOKUDO_TRY(e.run_timestep(t, 0, sink, nullptr));
    sink.end_timestep(e, e.summary().zero_voxels - zero_before);
  }
  MappingStats m;
  for (const auto& s : e.stats_per_timestep()) m.merge(s);
  SOKUDO_TRY(e.write_tables(writer, dirs, m, sink.fill_sum, sink.fill_count));
  e.summary().bytes_read_per_process = {reader.bytes_read()};
  return e.summary();
}

}  // namespace sokudo
