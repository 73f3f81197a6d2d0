// box_pixel_rect (player/camera.cpp), the pixels the ray march is dispatched over: every pixel
// whose ray (as the shader builds it, from the pixel centre) meets the box must lie inside the
// rectangle, or the picture loses it; and the rectangle is no larger than those pixels' own
// bounding rectangle plus its margin, or the dispatch does work no ray needs. Brute force over
// every pixel, perspective and orthographic, orbiting cameras, boxes inside, around and beside
// the volume; a camera inside the box gets the whole image.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "player/camera.h"

namespace sokudo {
namespace {

bool ray_meets(const RaySetup& r, double cx, double cy, const glm::dvec3& lo, const glm::dvec3& hi) {
  glm::dvec3 o, d;
  if (r.ortho) {
    o = r.corner + cx * r.du + cy * r.dv, d = r.forward;
  } else {
    o = r.eye, d = glm::normalize(r.corner + cx * r.du + cy * r.dv);
  }
  double t0 = 0, t1 = 1e300;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (o[k] < lo[k] || o[k] > hi[k]) return false;
      continue;
    }
    double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    t0 = std::max(t0, std::min(a, b)), t1 = std::min(t1, std::max(a, b));
  }
  return t1 > t0;
}

TEST(PixelRect, HoldsEveryPixelWhoseRayMeetsTheBoxAndLittleMore) {
  const double dims[3] = {120, 90, 60};
  const uint32_t w = 96, h = 64;
  const glm::dvec3 boxes[][2] = {{{0, 0, 0}, {120, 90, 60}},
                                 {{30, 20, 10}, {70, 40, 35}},
                                 {{100, 5, 50}, {120, 30, 60}},
                                 {{-40, -40, -40}, {160, 130, 100}}};
  int checked = 0, tight = 0;
  for (bool ortho : {false, true})
    for (const char* view : {"iso", "+x", "-y", "+z"})
      for (double zoom : {0.5, 1.0, 3.0})
        for (int turn = 0; turn < 4; ++turn) {
          auto cam = make_camera(view, dims, ortho, zoom);
          ASSERT_TRUE(cam);
          orbit(cam.value(), 37.0 * turn, 11.0 * turn);
          const RaySetup r = ray_setup(cam.value(), w, h);
          for (const auto& box : boxes) {
            const PixelRect rect = box_pixel_rect(r, box[0], box[1], w, h);
            uint32_t x0 = w, x1 = 0, y0 = h, y1 = 0;
            for (uint32_t y = 0; y < h; ++y)
              for (uint32_t x = 0; x < w; ++x) {
                if (!ray_meets(r, x + 0.5, y + 0.5, box[0], box[1])) continue;
                ASSERT_TRUE(x >= rect.x0 && x < rect.x1 && y >= rect.y0 && y < rect.y1)
                    << view << " ortho " << ortho << " zoom " << zoom << " turn " << turn << " pixel " << x << "," << y;
                x0 = std::min(x0, x), x1 = std::max(x1, x + 1), y0 = std::min(y0, y), y1 = std::max(y1, y + 1);
              }
            if (x1 == 0) continue;  // the box is not in view
            ++checked;
            // Tight (the margin of 1-2 pixels a side, no more) for boxes inside the volume, as the
            // content box always is: the rays start outside the volume's bounding sphere, so part
            // of the larger box lies behind where they start and its pixels see less of it.
            // Also only where the box's picture lies inside the image: cut by an edge, the part in
            // view can be narrower than the whole picture's rectangle clamped to the image.
            if (&box == &boxes[3] || x0 == 0 || y0 == 0 || x1 == w || y1 == h) continue;
            ++tight;
            EXPECT_LE(x0 - rect.x0, 3u);
            EXPECT_LE(rect.x1 - x1, 3u);
            EXPECT_LE(y0 - rect.y0, 3u);
            EXPECT_LE(rect.y1 - y1, 3u);
          }
        }
  EXPECT_GT(checked, 100);
  EXPECT_GT(tight, 50);
}

TEST(PixelRect, EmptyBoxGivesNoPixelsAndAnEyeInsideGivesTheWholeImage) {
  const double dims[3] = {64, 64, 64};
  auto cam = make_camera("iso", dims, false, 1.0);
  ASSERT_TRUE(cam);
  const RaySetup r = ray_setup(cam.value(), 32, 32);
  const PixelRect none = box_pixel_rect(r, {10, 10, 10}, {5, 20, 20}, 32, 32);
  EXPECT_EQ(none.x1, none.x0);
  const PixelRect all = box_pixel_rect(r, r.eye - 1.0, r.eye + 1.0, 32, 32);
  EXPECT_EQ(all.x0, 0u);
  EXPECT_EQ(all.y0, 0u);
  EXPECT_EQ(all.x1, 32u);
  EXPECT_EQ(all.y1, 32u);
}

TEST(CameraViews, EveryCornerViewLooksFromItsCornerAtTheCentre) {
  const double dims[3] = {64, 48, 32};
  for (int k = 0; k < 8; ++k) {
    const glm::dvec3 corner(k & 1 ? -1 : 1, k & 2 ? -1 : 1, k & 4 ? -1 : 1);
    std::string name;
    for (int a = 0; a < 3; ++a) name += std::string(corner[a] > 0 ? "+" : "-") + "xyz"[a];
    auto c = make_camera(name, dims, false, 1.0);
    ASSERT_TRUE(c.is_ok()) << name;
    EXPECT_NEAR(glm::length(c->forward - glm::normalize(-corner)), 0, 1e-12) << name;
    EXPECT_NEAR(glm::dot(c->forward, c->right), 0, 1e-12) << name;
    EXPECT_NEAR(glm::dot(c->forward, c->down), 0, 1e-12) << name;
  }
  auto iso = make_camera("iso", dims, false, 1.0), ppp = make_camera("+x+y+z", dims, false, 1.0);
  ASSERT_TRUE(iso.is_ok() && ppp.is_ok());
  EXPECT_EQ(iso->forward, ppp->forward);
  EXPECT_EQ(iso->down, ppp->down);
  for (const char* bad : {"+y+x+z", "+x+y", "x+y+z+", "+x+y+w", "iso "})
    EXPECT_FALSE(make_camera(bad, dims, false, 1.0).is_ok()) << bad;
}

}  // namespace
}  // namespace sokudo
