// Meshes far from the origin (CAD in millimetres, ~1e7 units out) with features a few float
// steps wide: q16 positions decoded by the format's rule (MeshView) stay within the recorded
// position_error_bound of the source floats, and every meshlet sphere, page sphere and page box
// contains what it claims to, checked in double precision against the decoded vertices.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <tuple>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

struct Mesh {
  std::vector<std::array<float, 3>> v;
  std::vector<std::array<uint32_t, 3>> f;
};

// A 60 x 60 quad grid over 3000 x 3000 units with a gentle relief, a fan of 300 triangles whose
// edges are 1 to 3 units (1 to 3 float steps at this distance), and a coarse grid 200000 units
// wide, all offset by ~1e7.
Mesh far_cad_mesh() {
  const double O[3] = {1.0e7, 1.25e7, -9.5e6};
  Mesh m;
  const int n = 60;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.v.push_back(
          {float(O[0] + i * 50.0), float(O[1] + j * 50.0), float(O[2] + 40 * std::sin(i * 0.3) * std::cos(j * 0.2))});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const uint32_t a = uint32_t(j * (n + 1) + i), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
      m.f.push_back({a, b, d});
      m.f.push_back({a, d, c});
    }
  // The fan: centre plus 300 rim points on integer offsets (exact floats near 1e7).
  const uint32_t centre = uint32_t(m.v.size());
  m.v.push_back({float(O[0] + 1500), float(O[1] + 1500), float(O[2] + 100)});
  const int rim = 300;
  for (int k = 0; k < rim; ++k) {
    const double ang = 2 * M_PI * k / rim;
    const double r = 2.0 + (k % 3);  // 2..4 units out
    m.v.push_back({float(O[0] + 1500 + std::round(r * std::cos(ang) * 4) / 4),
                   float(O[1] + 1500 + std::round(r * std::sin(ang) * 4) / 4), float(O[2] + 100 + (k % 2))});
  }
  for (int k = 0; k < rim; ++k) m.f.push_back({centre, centre + 1 + uint32_t(k), centre + 1 + uint32_t((k + 1) % rim)});
  // A coarse 20 x 20 grid 200000 units wide (a hall in millimetres): its pages' q16 steps
  // (~3 units) exceed the float step, so quantization error shows.
  const uint32_t base = uint32_t(m.v.size());
  for (int j = 0; j <= 20; ++j)
    for (int i = 0; i <= 20; ++i)
      m.v.push_back({float(O[0] - 50000 + i * 10000.0 + (i * 7919 + j * 104729) % 997),
                     float(O[1] - 50000 + j * 10000.0 + (i * 104729 + j * 7919) % 991),
                     float(O[2] - 5000 + (i * j) % 13)});
  for (int j = 0; j < 20; ++j)
    for (int i = 0; i < 20; ++i) {
      const uint32_t a = base + uint32_t(j * 21 + i), b = a + 1, c = a + 21, d = c + 1;
      m.f.push_back({a, b, d});
      m.f.push_back({a, d, c});
    }
  return m;
}

void write_obj(const std::string& path, const Mesh& m) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr);
  for (const auto& v : m.v) std::fprintf(f, "v %.9g %.9g %.9g\n", double(v[0]), double(v[1]), double(v[2]));
  for (const auto& t : m.f) std::fprintf(f, "f %u %u %u\n", t[0] + 1, t[1] + 1, t[2] + 1);
  std::fclose(f);
}

// Nearest source vertex (per-axis Chebyshev distance) through a grid of 1-unit cells.
class NearestVertex {
 public:
  explicit NearestVertex(const Mesh& m) : m_(m) {
    for (uint32_t i = 0; i < m.v.size(); ++i) cells_.emplace(key(m.v[i][0], m.v[i][1], m.v[i][2]), i);
  }
  // Largest per-axis distance to the nearest source vertex within `reach` cells; -1 if none.
  double distance(const float p[3], int reach) const {
    const auto [cx, cy, cz] = key(p[0], p[1], p[2]);
    double best = -1;
    for (int64_t dz = -reach; dz <= reach; ++dz)
      for (int64_t dy = -reach; dy <= reach; ++dy)
        for (int64_t dx = -reach; dx <= reach; ++dx) {
          auto [lo, hi] = cells_.equal_range({cx + dx, cy + dy, cz + dz});
          for (auto it = lo; it != hi; ++it) {
            const auto& s = m_.v[it->second];
            double d = 0;
            for (int a = 0; a < 3; ++a) d = std::max(d, std::fabs(double(p[a]) - double(s[a])));
            if (best < 0 || d < best) best = d;
          }
        }
    return best;
  }

 private:
  using Key = std::tuple<int64_t, int64_t, int64_t>;
  static Key key(float x, float y, float z) {
    return {int64_t(std::floor(double(x))), int64_t(std::floor(double(y))), int64_t(std::floor(double(z)))};
  }
  const Mesh& m_;
  std::multimap<Key, uint32_t> cells_;
};

}  // namespace

TEST(Numerics, FarFromTheOriginQ16MeshStaysWithinItsBoundAndSpheresHoldEveryVertex) {
  TempDir d;
  const Mesh m = far_cad_mesh();
  write_obj(d.file("part.obj"), m);
  auto r = test::run_sokudo({"mesh", d.file("part.obj"), "-o", d.file("m.sok"), "--positions", "q16", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto a = Archive::open(d.file("m.sok"));
  ASSERT_TRUE(a.is_ok()) << a.status().message();
  auto obj = (*a)->default_object(uint32_t(sok::ObjectKind::kMesh), "");
  ASSERT_TRUE(obj.is_ok()) << obj.status().message();
  auto mv = MeshView::open(**a, *obj);
  ASSERT_TRUE(mv.is_ok()) << mv.status().message();
  const sok::MeshParams& P = mv->params();
  ASSERT_EQ(P.position_format, uint8_t(sok::PositionFormat::kQ16));
  EXPECT_EQ(P.triangle_count, m.f.size()) << "no triangle of the small features may become degenerate";
  EXPECT_EQ(P.degenerate_count, 0u);
  const double bound = P.position_error_bound;
  const NearestVertex nearest(m);
  double max_err = 0, worst_sphere = 0, worst_page_sphere = 0;
  uint64_t vertices = 0, outside_box = 0, unmatched = 0;
  for (uint32_t pg = 0; pg < mv->pages().size(); ++pg) {
    const sok::MeshPageRecord& rec = mv->pages()[pg];
    DecodedPage page;
    ASSERT_TRUE(mv->decode_page(pg, page).is_ok());
    for (uint32_t k = rec.first_meshlet; k < rec.first_meshlet + rec.meshlet_count; ++k) {
      const sok::MeshletRecord& ml = mv->meshlets()[k];
      for (uint32_t i = 0; i < ml.vertex_count; ++i) {
        float p[3];
        page.position(ml.vertex_offset + i, p);
        ++vertices;
        const double e = nearest.distance(p, 3);
        if (e < 0) {
          ++unmatched;
          continue;
        }
        max_err = std::max(max_err, e);
        EXPECT_LE(e, bound + 1e-9) << "page " << pg << " meshlet " << k;
        double dist2 = 0;
        for (int ax = 0; ax < 3; ++ax) {
          const double dd = double(p[ax]) - double(ml.center[ax]);
          dist2 += dd * dd;
          if (p[ax] < rec.box_min[ax] || p[ax] > rec.box_max[ax]) ++outside_box;
        }
        // How far the vertex lies outside its meshlet's sphere (<= 0 inside).
        worst_sphere = std::max(worst_sphere, std::sqrt(dist2) - double(ml.radius));
      }
      double c2 = 0;
      for (int ax = 0; ax < 3; ++ax) c2 += std::pow(double(ml.center[ax]) - double(rec.sphere[ax]), 2);
      worst_page_sphere = std::max(worst_page_sphere, std::sqrt(c2) + double(ml.radius) - double(rec.sphere[3]));
    }
  }
  EXPECT_EQ(unmatched, 0u) << "decoded vertices more than 3 units away from every source vertex";
  EXPECT_EQ(vertices, P.meshlet_vertex_count);
  EXPECT_LE(max_err, bound);
  EXPECT_LE(worst_sphere, 0.0) << "a decoded vertex lies outside its meshlet's bounding sphere";
  EXPECT_LE(worst_page_sphere, 0.0) << "a meshlet sphere pokes out of its page's sphere";
  EXPECT_EQ(outside_box, 0u) << "decoded vertices outside their page box";
  // The coarse grid's pages quantize in steps larger than the float step: the bound is not 0,
  // and at most half a quantization step of the largest page plus half a float step at 1.25e7.
  EXPECT_GT(max_err, 0.0);
  double largest_half_step = 0;
  for (const auto& rec : mv->pages())
    for (int ax = 0; ax < 3; ++ax) largest_half_step = std::max(largest_half_step, double(rec.q_scale[ax]) / 2);
  EXPECT_LE(bound, largest_half_step + 0.5);
  std::printf("q16 at 1e7: bound %.6g, measured %.6g, largest half step %.6g, %llu vertices\n", bound, max_err,
              largest_half_step, (unsigned long long)vertices);
}
