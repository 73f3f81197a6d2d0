// The CPU half of meshlet rendering, without a GPU: the draw pass's matrices put every point of a
// pixel's ray on that pixel's centre (so meshes and ray-marched volumes line up), the frustum
// planes agree with the projection, scene mapping keeps spheres conservative, and page selection
// keeps every page a view can see.
#include <gtest/gtest.h>

#include <random>

#include "formats/archive/mesh_view.h"
#include "player/camera.h"
#include "player/mesh_visibility.h"

using namespace sokudo;

namespace {

glm::dvec3 project(const MeshViewSetup& v, const glm::dvec3& p, double* depth) {
  const glm::dvec4 c = v.view_proj * glm::dvec4(p, 1.0);
  *depth = c.z / c.w;
  return glm::dvec3(c) / c.w;
}

}  // namespace

TEST(MeshView, RaysOfEachPixelProjectToItsCentre) {
  const double dims[3] = {200, 120, 90};
  for (bool ortho : {false, true}) {
    for (const std::string view : {"+z", "-x", "iso"}) {
      auto cam = make_camera(view, dims, ortho, 1.3);
      ASSERT_TRUE(cam);
      orbit(cam.value(), 17, 9);
      const uint32_t W = 160, H = 100;
      const RaySetup r = ray_setup(cam.value(), W, H);
      const glm::dvec3 centre(100, 60, 45);
      const double radius = glm::length(centre);
      const MeshViewSetup v = mesh_view(r, W, H, centre, radius);
      for (uint32_t py : {0u, 37u, 99u})
        for (uint32_t px : {0u, 80u, 159u}) {
          const glm::dvec2 c(px + 0.5, py + 0.5);
          glm::dvec3 o, d;
          if (ortho)
            o = r.corner + c.x * r.du + c.y * r.dv, d = r.forward;
          else
            o = r.eye, d = glm::normalize(r.corner + c.x * r.du + c.y * r.dv);
          double prev = -1;
          // Points inside the scene sphere, front to back.
          const double tc = glm::dot(centre - o, d);
          const double h = glm::length(centre - o - tc * d);
          if (h >= radius) continue;  // this pixel's ray misses the scene
          const double half_chord = std::sqrt(radius * radius - h * h);
          for (double t : {tc - 0.9 * half_chord, tc, tc + 0.9 * half_chord}) {
            double depth;
            const glm::dvec3 ndc = project(v, o + t * d, &depth);
            EXPECT_NEAR((ndc.x + 1) * 0.5 * W, c.x, 1e-6) << view << " ortho " << ortho;
            EXPECT_NEAR((ndc.y + 1) * 0.5 * H, c.y, 1e-6) << view << " ortho " << ortho;
            EXPECT_GT(depth, prev) << "depth grows along the ray";
            EXPECT_GE(depth, 0.0);
            EXPECT_LE(depth, 1.0);
            prev = depth;
          }
        }
    }
  }
}

TEST(MeshView, FrustumPlanesAgreeWithTheProjection) {
  const double dims[3] = {64, 64, 64};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-150, 250);
  for (bool ortho : {false, true}) {
    auto cam = make_camera("iso", dims, ortho, 2.0);
    const RaySetup r = ray_setup(cam.value(), 64, 48);
    const MeshViewSetup v = mesh_view(r, 64, 48, glm::dvec3(32), 56);
    for (int i = 0; i < 2000; ++i) {
      const glm::dvec3 p(u(rng), u(rng), u(rng));
      const glm::dvec4 c = v.view_proj * glm::dvec4(p, 1.0);
      const bool inside = c.w > 0 && std::abs(c.x) <= c.w && std::abs(c.y) <= c.w && c.z >= 0 && c.z <= c.w;
      // A point (radius 0) is in the frustum exactly when its clip coordinates are; allow a hair
      // for points on a plane.
      const double eps = 1e-9 * (1 + glm::length(p));
      if (sphere_in_frustum(v, p, eps) != inside) {
        EXPECT_TRUE(sphere_in_frustum(v, p, 1e-6) && !sphere_in_frustum(v, p, -1e-6)) << "not on a plane";
      }
    }
  }
}

TEST(MeshView, SceneMappedSpheresStillContainTheirPoints) {
  // A CAD part 1e7 mm from the origin, mapped into a volume's voxel space (origin near it,
  // anisotropic spacing): the moved sphere contains the moved points and the cone is dropped.
  SceneMap map;
  map.offset = glm::dvec3(1e7, -2e7, 5e6);
  map.scale = glm::dvec3(1 / 0.25, 1 / 0.25, 1 / 0.7);
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0, 1);
  for (int k = 0; k < 200; ++k) {
    const glm::dvec3 c = map.offset + glm::dvec3(n(rng), n(rng), n(rng)) * 50.0;
    sok::MeshletRecord m{};
    for (int a = 0; a < 3; ++a) m.center[a] = float(c[a]), m.cone_apex[a] = float(c[a]), m.cone_axis[a] = a == 2;
    m.radius = 3.0f;
    m.cone_cutoff = 0.5f;
    const sok::MeshletRecord s = meshlet_in_scene(m, map);
    EXPECT_EQ(s.cone_cutoff, 1.0f);
    const glm::dvec3 mc(m.center[0], m.center[1], m.center[2]), sc(s.center[0], s.center[1], s.center[2]);
    for (int i = 0; i < 20; ++i) {
      glm::dvec3 dir(n(rng), n(rng), n(rng));
      const glm::dvec3 p = mc + glm::normalize(dir) * double(m.radius);  // on the model sphere
      EXPECT_LE(glm::length(map.to_scene(p) - sc), double(s.radius));
    }
  }
  SceneMap iso;
  iso.scale = glm::dvec3(2.0);
  sok::MeshletRecord m{};
  m.cone_cutoff = 0.5f;
  EXPECT_EQ(meshlet_in_scene(m, iso).cone_cutoff, 0.5f) << "a uniform scale keeps the cone";
}

TEST(MeshView, PageSelectionKeepsEveryPageInView) {
  const double dims[3] = {100, 100, 100};
  auto cam = make_camera("+z", dims, false, 3.0);
  const RaySetup r = ray_setup(cam.value(), 64, 64);
  const MeshViewSetup v = mesh_view(r, 64, 64, glm::dvec3(50), 87);
  std::vector<sok::MeshPageRecord> pages(1000);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 100);
  for (auto& p : pages) {
    p = sok::MeshPageRecord{};
    for (int a = 0; a < 3; ++a) p.sphere[a] = float(u(rng));
    p.sphere[3] = 2;
  }
  SceneMap map;
  std::vector<MeshViewSetup> views = {v};
  const auto sel = select_pages(pages, map, views);
  std::vector<char> chosen(pages.size(), 0);
  for (uint32_t i : sel) chosen[i] = 1;
  size_t in_view = 0;
  for (size_t i = 0; i < pages.size(); ++i) {
    const glm::dvec3 c(pages[i].sphere[0], pages[i].sphere[1], pages[i].sphere[2]);
    const bool visible = sphere_in_frustum(v, c, pages[i].sphere[3]);
    in_view += visible;
    if (visible) {
      EXPECT_TRUE(chosen[i]) << i;
    }
  }
  EXPECT_GT(in_view, 0u);
  EXPECT_LT(sel.size(), pages.size()) << "a close-up leaves pages out";
  // Nearest first.
  for (size_t i = 1; i < sel.size(); ++i) {
    const auto& a = pages[sel[i - 1]].sphere;
    const auto& b = pages[sel[i]].sphere;
    EXPECT_LE(glm::length(glm::dvec3(a[0], a[1], a[2]) - v.eye),
              glm::length(glm::dvec3(b[0], b[1], b[2]) - v.eye) + 1e-9);
  }
}
