#include "tools/archive_verify.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <mutex>

namespace sokudo {

namespace {

struct Span {
  uint64_t begin, end;
  std::string what;
};

void verify_volume(const Archive& a, size_t object, VerifyReport& rep, std::vector<Span>& spans) {
  auto v = VolumeView::open(a, object);
  if (!v) {
    rep.problems.push_back(v.status().message());
    return;
  }
  std::mutex m;
  for (uint32_t t = 0; t < v->timesteps(); ++t)
    for (uint32_t l = 0; l < v->levels(); ++l) {
      const auto entries = v->bricks(t, l);
      std::vector<std::string> bad(entries.size());
      tbb::parallel_for(size_t(0), entries.size(), [&](size_t i) {
        // Empty and constant bricks have no payload and always decode: only stored ones can be
        // damaged (decoding the others cost minutes on sparse archives of millions of bricks).
        const uint8_t state = entries[i].state;
        if (state == uint8_t(sok::BrickState::kEmpty) || state == uint8_t(sok::BrickState::kConstant)) return;
        thread_local std::vector<unsigned char> buf;
        buf.resize(v->brick_bytes());
        Status s = v->decode_brick(t, l, i, buf.data(), true);
        if (!s.is_ok()) bad[i] = s.message();
      });
      for (size_t i = 0; i < entries.size(); ++i) {
        if (!bad[i].empty()) rep.problems.push_back(bad[i]);
        const auto& e = entries[i];
        if (e.state == uint8_t(sok::BrickState::kStored)) {
          spans.push_back({e.offset, e.offset + e.stored_size,
                           "volume '" + a.object_name(object) + "' time " + std::to_string(t) + " level " +
                               std::to_string(l) + " brick " + std::to_string(i)});
          rep.payload_bytes += e.stored_size;
        }
      }
      rep.bricks_checked += entries.size();
    }
}

}  // namespace

VerifyReport verify_archive(const Archive& a) {
  VerifyReport rep;
  std::vector<Span> spans;
  for (size_t o = 0; o < a.object_count(); ++o) {
    const auto kind = a.object(o).kind;
    if (kind == uint32_t(sok::ObjectKind::kVolume)) verify_volume(a, o, rep, spans);
    else if (kind == uint32_t(sok::ObjectKind::kMesh)) verify_mesh_object(a, o, rep);
    else rep.problems.push_back(a.where("object '" + a.object_name(o) + "' has unknown kind"));
  }
  std::sort(spans.begin(), spans.end(), [](const Span& x, const Span& y) { return x.begin < y.begin; });
  for (size_t i = 1; i < spans.size(); ++i) {
    if (spans[i].begin < spans[i - 1].end) {
      rep.problems.push_back(a.where(spans[i].what + " payload overlaps " + spans[i - 1].what));
    }
  }
  return rep;
}

}  // namespace sokudo
