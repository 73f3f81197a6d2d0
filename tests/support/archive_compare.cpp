#include "tests/support/archive_compare.h"

#include <gtest/gtest.h>

#include <cstring>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"

namespace sokudo::test {

void expect_same_bricks(const std::string& whole_path, const std::string& tiled_path, uint64_t& shared_out) {
  auto wa = Archive::open(whole_path), ta = Archive::open(tiled_path);
  ASSERT_TRUE(wa.is_ok() && ta.is_ok());
  auto w = VolumeView::open(**wa, 0), b = VolumeView::open(**ta, 0);
  ASSERT_TRUE(w.is_ok() && b.is_ok());
  EXPECT_EQ(std::memcmp(&w->params(), &b->params(), sizeof(sok::VolumeParams)), 0) << "volume parameters differ";
  ASSERT_EQ(w->levels(), b->levels());
  ASSERT_EQ(w->timesteps(), b->timesteps());
  uint64_t compared = 0, stored = 0, shared = 0;
  for (uint32_t t = 0; t < w->timesteps(); ++t)
    for (uint32_t l = 0; l < w->levels(); ++l) {
      sok::LevelRecord lw = w->level(t, l), lb = b->level(t, l);
      lw.directory_section = lb.directory_section = 0;
      EXPECT_EQ(std::memcmp(&lw, &lb, sizeof lw), 0) << "level record t " << t << " level " << l;
      const auto dw = w->bricks(t, l), db = b->bricks(t, l);
      ASSERT_EQ(dw.size(), db.size());
      for (size_t i = 0; i < dw.size(); ++i, ++compared) {
        sok::BrickEntry ew = dw[i], eb = db[i];
        ew.offset = eb.offset = 0;
        ASSERT_EQ(std::memcmp(&ew, &eb, sizeof ew), 0) << "t " << t << " level " << l << " brick " << i;
        if (dw[i].state != uint8_t(sok::BrickState::kStored)) continue;
        ++stored;
        ASSERT_EQ(std::memcmp((*wa)->data() + dw[i].offset, (*ta)->data() + db[i].offset, dw[i].stored_size), 0)
            << "payload of t " << t << " level " << l << " brick " << i;
        if (t == 0) continue;
        const bool sw = w->bricks(t - 1, l)[i].offset == dw[i].offset,
                   sb = b->bricks(t - 1, l)[i].offset == db[i].offset;
        EXPECT_EQ(sw, sb) << "sharing of t " << t << " level " << l << " brick " << i;
        shared += sw;
      }
    }
  EXPECT_GT(compared, 0u);
  EXPECT_GT(stored, 0u);
  shared_out = shared;
}

}  // namespace sokudo::test
