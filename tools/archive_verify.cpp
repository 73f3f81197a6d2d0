#include "tools/archive_verify.h"
#include "formats/archive/volume_view.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <span>

namespace sokudo {

namespace {

void verify_volume(const Archive& a, size_t object, VerifyReport& rep, std::vector<PayloadSpan>& spans) {
  auto v = VolumeView::open(a, object);
  if (!v) {
    rep.problems.push_back(v.status().message());
    return;
  }
  for (uint32_t t = 0; t < v->timesteps(); ++t)
    for (uint32_t l = 0; l < v->levels(); ++l) {
      const auto entries = v->bricks(t, l);
      // Empty and constant bricks have no payload and always decode: only stored ones can be
      // damaged (decoding the others cost minutes on sparse archives of millions of bricks), and
      // stored bricks are always listed (a paged directory's absent pages hold none).
      std::vector<std::pair<uint64_t, sok::BrickEntry>> stored;
      entries.for_each_listed([&](uint64_t i, const sok::BrickEntry& e) {
        if (e.state == uint8_t(sok::BrickState::kStored)) stored.emplace_back(i, e);
      });
      std::vector<std::string> bad(stored.size());
      tbb::parallel_for(size_t(0), stored.size(), [&](size_t k) {
        thread_local std::vector<unsigned char> buf;
        buf.resize(v->brick_bytes());
        Status s = v->decode_brick(t, l, stored[k].first, buf.data(), true);
        if (!s.is_ok()) bad[k] = s.message();
      });
      const BrickDirectory before = t > 0 ? v->bricks(t - 1, l) : BrickDirectory();
      for (size_t k = 0; k < stored.size(); ++k) {
        if (!bad[k].empty()) rep.problems.push_back(bad[k]);
        const auto& [i, e] = stored[k];
        const std::string what = "volume '" + a.object_name(object) + "' time " + std::to_string(t) + " level " +
                                 std::to_string(l) + " brick " + std::to_string(i);
        // A payload shared with the same brick of the previous time step (tools/payload_sharing.h)
        // is that brick's range again, and must describe the same bytes the same way.
        const sok::BrickEntry prev = i < before.size() ? before[i] : sok::BrickEntry{};
        if (i < before.size() && prev.state == e.state && prev.offset == e.offset) {
          if (!sok::same_payload_description(prev, e)) {
            rep.problems.push_back(a.where(what + " shares the payload of time " + std::to_string(t - 1) +
                                           " but records another size, codec or checksum"));
          }
          ++rep.shared_bricks;
          continue;
        }
        spans.push_back({e.offset, e.offset + e.stored_size, what});
        rep.payload_bytes += e.stored_size;
      }
      rep.bricks_checked += entries.size();
    }
}

}  // namespace

VerifyReport verify_archive(const Archive& a) {
  VerifyReport rep;
  std::vector<PayloadSpan> spans;
  for (size_t o = 0; o < a.object_count(); ++o) {
    const auto kind = a.object(o).kind;
    if (kind == uint32_t(sok::ObjectKind::kVolume))
      verify_volume(a, o, rep, spans);
    else if (kind == uint32_t(sok::ObjectKind::kMesh))
      verify_mesh_object(a, o, rep, spans);
    else
      rep.problems.push_back(a.where("object '" + a.object_name(o) + "' has unknown kind"));
  }
  // Tables share the payload area (they are written between an object's payloads).
  for (uint32_t i = 0; i < a.sections().size(); ++i) {
    const auto& sec = a.sections()[i];
    spans.push_back({sec.offset, sec.offset + sec.size, "table section " + std::to_string(i)});
  }
  // Every range inside the payload area (after the header, before the table of contents) and
  // disjoint from all others: after sorting by start, a range overlaps an earlier one exactly
  // when it starts before the largest end seen so far.
  const uint64_t limit = a.header().toc_offset;
  std::erase_if(spans, [](const PayloadSpan& s) { return s.end == s.begin; });
  std::sort(spans.begin(), spans.end(), [](const PayloadSpan& x, const PayloadSpan& y) {
    return x.begin < y.begin || (x.begin == y.begin && x.end < y.end);
  });
  size_t reach = SIZE_MAX;  // the span with the largest end so far
  for (size_t i = 0; i < spans.size(); ++i) {
    const auto& s = spans[i];
    if (s.begin < sizeof(sok::FileHeader) || s.end < s.begin || !range_ok(s.begin, s.end - s.begin, limit)) {
      rep.problems.push_back(a.where(s.what + " payload [" + std::to_string(s.begin) + ", " + std::to_string(s.end) +
                                     ") lies outside the payload area [" + std::to_string(sizeof(sok::FileHeader)) +
                                     ", " + std::to_string(limit) + ")"));
    }
    if (reach != SIZE_MAX && s.begin < spans[reach].end) {
      rep.problems.push_back(a.where(s.what + " payload overlaps " + spans[reach].what));
    }
    if (reach == SIZE_MAX || s.end > spans[reach].end) reach = i;
  }
  return rep;
}

}  // namespace sokudo
