#include "tools/volume_converter.h"

#include <utility>

#include "tools/payload_sharing.h"
#include "tools/volume_engine.h"

namespace sokudo {

namespace {

// The serial sink: payloads go to the archive as soon as they exist, in directory order; a payload
// that repeats the same brick's in the previous time step is not written again.
class WriterSink : public LayerSink {
 public:
  WriterSink(ArchiveWriter& w, const LodSchedule& s, std::vector<std::vector<sok::BrickEntry>>& dirs)
      : w_(w), s_(s), dirs_(dirs) {}
  Status take(uint32_t t, LayerId id, uint64_t brick, BrickSlot& slot) override {
    const size_t index = size_t(id.layer * s_.bricks_per_layer(id.level) + brick);
    if (slot.entry.state == uint8_t(sok::BrickState::kStored)) {
      const sok::BrickEntry* prev = t > 0 ? &dirs_[size_t(t - 1) * s_.levels() + id.level][index] : nullptr;
      auto repeats =
          prev ? repeats_payload(*prev, prev->offset, slot.entry, slot.payload,
                                 [this](uint64_t at, void* dst, size_t n) { return w_.read_back(at, dst, n); })
               : Result<bool>(false);
      if (!repeats) return repeats.status();
      if (*repeats) {
        slot.entry.offset = prev->offset;
      } else {
        auto off = w_.append_payload(slot.payload.data(), slot.payload.size());
        if (!off) return off.status();
        slot.entry.offset = *off;
      }
    }
    if (!fill_by_brick_.empty() && id.level == 0)
      fill_by_brick_[index] = slot.fill_sum;
    else
      fill_sum += slot.fill_sum;
    fill_count += slot.fill_count;
    dirs_[size_t(t) * s_.levels() + id.level][index] = slot.entry;
    return Status::ok();
  }
  // Bricks arriving out of directory order (bands of rows): their fill sums are kept per brick
  // and added in directory order at the end of each time step, the whole-slab path's order.
  void keep_fill_by_brick() { fill_by_brick_.assign(size_t(s_.bricks_per_layer(0) * s_.layers(0)), 0.0); }
  void end_timestep() {
    for (double& v : fill_by_brick_) fill_sum += std::exchange(v, 0.0);
  }
  double fill_sum = 0;
  uint64_t fill_count = 0;

 private:
  ArchiveWriter& w_;
  const LodSchedule& s_;
  std::vector<std::vector<sok::BrickEntry>>& dirs_;
  std::vector<double> fill_by_brick_;
};

}  // namespace

Result<VolumeConvertSummary> convert_volume(VolumeReader& reader, const VolumeConvertOptions& options,
                                            ArchiveWriter& writer) {
  VolumeEngine e(reader, options);
  SOKUDO_TRY(e.prepare(1, nullptr));
  auto dirs = e.empty_directories();
  WriterSink sink(writer, e.schedule(), dirs);
  if (e.tile_rows()) sink.keep_fill_by_brick();
  for (uint32_t t = 0; t < reader.info().timesteps; ++t) {
    SOKUDO_TRY(e.run_timestep(t, 0, sink, nullptr));
    sink.end_timestep();
  }
  MappingStats m;
  for (const auto& s : e.stats_per_timestep()) m.merge(s);
  SOKUDO_TRY(e.write_tables(writer, dirs, m, sink.fill_sum, sink.fill_count));
  e.summary().bytes_read_per_process = {reader.bytes_read()};
  return e.summary();
}

}  // namespace sokudo
