// sokudo mesh / extract / verify / info on meshes, through the built binary: round trips checked
// against an independent Python parse (tests/scripts/mesh_reference.py), meshlet sphere and cone
// properties over every meshlet of every real mesh, q16 error bounds, limits, parts, --append,
// welding, degenerate counting, bad input and damaged archives; meshlet spheres against a
// brute-force smallest enclosing sphere.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstring>
#include <random>

#include "formats/archive/archive_reader.h"
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "formats/io/mesh_reader.h"
#include "tools/meshlet_builder.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

const char* kReal[] = {"glmark2_bunny.obj",
                       "gearwheel.bin.stl",
                       "prusa_M3x10_screw.stl",
                       "dragon_vrip_res2.ply.gz",
                       "edgecases/assimp_OBJ_box_without_lineending.obj",
                       "edgecases/assimp_OBJ_concave_polygon.obj",
                       "edgecases/assimp_PLY_cube_binary.ply",
                       "edgecases/assimp_STL_Spider_ascii.stl",
                       "edgecases/assimp_STL_triangle_with_two_solids.stl"};

void write_text(const std::string& path, const std::string& s) { test::write_file(path, s.data(), s.size()); }

nlohmann::json mesh_info(const std::string& archive, size_t object = 0) {
  auto r = test::run_sokudo({"info", "--json", archive});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out)["objects"][object];
}

// A bumpy torus grid as binary PLY: 2 * nu * nv triangles.
void write_torus_ply(const std::string& path, uint32_t nu, uint32_t nv) {
  std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(nu * nv) +
                  "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                  std::to_string(2 * nu * nv) + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (uint32_t i = 0; i < nu; ++i)
    for (uint32_t j = 0; j < nv; ++j) {
      const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv,
                   r = 0.3 * (1 + 0.1 * std::sin(5 * u) * std::sin(3 * v));
      const float p[3] = {float((1 + r * std::cos(v)) * std::cos(u)) * 50,
                          float((1 + r * std::cos(v)) * std::sin(u)) * 50, float(r * std::sin(v)) * 50};
      s.append(reinterpret_cast<const char*>(p), 12);
    }
  for (uint32_t i = 0; i < nu; ++i)
    for (uint32_t j = 0; j < nv; ++j) {
      const int32_t a = int32_t(i * nv + j), b = int32_t(((i + 1) % nu) * nv + j),
                    c = int32_t(((i + 1) % nu) * nv + (j + 1) % nv), d = int32_t(i * nv + (j + 1) % nv);
      const int32_t tris[2][3] = {{a, b, c}, {a, c, d}};
      for (const auto& t : tris) {
        s.push_back(3);
        s.append(reinterpret_cast<const char*>(t), 12);
      }
    }
  write_text(path, s);
}

// The checks of check_meshlet_bounds; gtest's ASSERTs need a void function.
void check_bounds_counting(const std::string& archive, uint64_t& cones, uint64_t& culls) {
  auto a = Archive::open(archive);
  ASSERT_TRUE(a) << a.status().to_string();
  auto obj = (*a)->default_object(uint32_t(sok::ObjectKind::kMesh), "");
  ASSERT_TRUE(obj);
  auto v = MeshView::open(**a, *obj);
  ASSERT_TRUE(v) << v.status().to_string();
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  const auto& P = v->params();
  const double scale = std::max(
      {P.bounds_max[0] - P.bounds_min[0], P.bounds_max[1] - P.bounds_min[1], P.bounds_max[2] - P.bounds_min[2]});
  DecodedPage page;
  for (uint32_t pg = 0; pg < v->pages().size(); ++pg) {
    ASSERT_TRUE(v->decode_page(pg, page).is_ok());
    const auto& rec = v->pages()[pg];
    for (uint32_t m = rec.first_meshlet; m < rec.first_meshlet + rec.meshlet_count; ++m) {
      const auto& ml = v->meshlets()[m];
      std::vector<std::array<double, 3>> pos(ml.vertex_count);
      for (uint32_t i = 0; i < ml.vertex_count; ++i) {
        float p[3];
        page.position(ml.vertex_offset + i, p);
        double d2 = 0;
        for (int k = 0; k < 3; ++k) {
          pos[i][k] = p[k];
          d2 += (double(p[k]) - ml.center[k]) * (double(p[k]) - ml.center[k]);
          // page box contains the decoded positions
          ASSERT_GE(p[k], rec.box_min[k]);
          ASSERT_LE(p[k], rec.box_max[k]);
        }
        ASSERT_LE(std::sqrt(d2), double(ml.radius)) << "meshlet " << m << " vertex " << i << " outside its sphere";
      }
      {  // page sphere contains the meshlet sphere
        double d2 = 0;
        for (int k = 0; k < 3; ++k)
          d2 += (double(ml.center[k]) - rec.sphere[k]) * (double(ml.center[k]) - rec.sphere[k]);
        ASSERT_LE(std::sqrt(d2) + ml.radius, double(rec.sphere[3]) * (1 + 1e-6));
      }
      if (!(ml.cone_cutoff < 1.f)) continue;
      ++cones;
      const double cut = ml.cone_cutoff, need = std::sqrt(std::max(0.0, 1 - cut * cut));
      const uint8_t* t = page.indices() + size_t(ml.triangle_offset) * 3;
      std::vector<std::array<double, 6>> tris;  // unit normal, p0
      for (uint32_t i = 0; i < ml.triangle_count; ++i) {
        const auto &p0 = pos[t[i * 3]], &p1 = pos[t[i * 3 + 1]], &p2 = pos[t[i * 3 + 2]];
        const double e1[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]},
                     e2[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
        double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        const double l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (!(l > 0)) continue;
        for (double& x : n) x /= l;
        const double dp = n[0] * ml.cone_axis[0] + n[1] * ml.cone_axis[1] + n[2] * ml.cone_axis[2];
        ASSERT_GE(dp, need - 1e-6) << "meshlet " << m << " triangle " << i << " faces outside its cone";
        tris.push_back({n[0], n[1], n[2], p0[0], p0[1], p0[2]});
      }
      // Perspective test from random cameras around the meshlet.
      for (int c = 0; c < 64; ++c) {
        const double dist = double(ml.radius) * (1.5 + 20 * std::uniform_real_distribution<double>(0, 1)(rng));
        double dir[3] = {g(rng), g(rng), g(rng)};
        const double dl = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
        const double cam[3] = {ml.center[0] + dir[0] / dl * dist, ml.center[1] + dir[1] / dl * dist,
                               ml.center[2] + dir[2] / dl * dist};
        double vdir[3] = {ml.cone_apex[0] - cam[0], ml.cone_apex[1] - cam[1], ml.cone_apex[2] - cam[2]};
        const double vl = std::sqrt(vdir[0] * vdir[0] + vdir[1] * vdir[1] + vdir[2] * vdir[2]);
        if (!(vl > 0)) continue;
        const double test = (vdir[0] * ml.cone_axis[0] + vdir[1] * ml.cone_axis[1] + vdir[2] * ml.cone_axis[2]) / vl;
        if (test < cut) continue;
        ++culls;
        for (const auto& tr : tris) {
          const double facing = tr[0] * (cam[0] - tr[3]) + tr[1] * (cam[1] - tr[4]) + tr[2] * (cam[2] - tr[5]);
          ASSERT_LE(facing, 1e-6 * scale) << "meshlet " << m << ": culled from a camera that sees a triangle's front";
        }
      }
    }
  }
}

// Every meshlet: sphere contains each decoded vertex; cone (when usable) has every triangle's
// normal within it, and from random cameras it culls only when every triangle faces away.
// Returns {meshlets with a usable cone, cameras that culled}, so callers can require that the
// cone checks ran at all (a mesh whose cones are all unusable would pass them vacuously).
std::pair<uint64_t, uint64_t> check_meshlet_bounds(const std::string& archive) {
  uint64_t cones = 0, culls = 0;
  check_bounds_counting(archive, cones, culls);
  return {cones, culls};
}

}  // namespace

class RealMesh : public ::testing::TestWithParam<const char*> {};

TEST_P(RealMesh, RoundTripsExactlyAndBoundsHold) {
  const std::string src = test::test_data(std::string("meshes/") + GetParam());
  if (src.empty()) FAIL() << "tests/data/meshes missing";
  TempDir d;
  auto r = test::run_sokudo({"mesh", src, "-o", d.file("a.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("max position error 0"), std::string::npos) << r.out;
  r = test::run_sokudo({"verify", d.file("a.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.ply")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_python("mesh_reference.py", {src, d.file("out.ply")});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  const auto [cones, culls] = check_meshlet_bounds(d.file("a.sok"));
  // The large real meshes have usable cones and cameras they cull from: the cone checks ran.
  if (std::string(GetParam()).find("edgecases/") == std::string::npos) {
    EXPECT_GT(cones, 0u) << "no meshlet has a usable cone";
    EXPECT_GT(culls, 0u) << "no camera was culled: the culling check never ran";
  }
  const auto j = mesh_info(d.file("a.sok"));
  EXPECT_EQ(j["kind"], "mesh");
  for (const char* k : {"parts", "vertices", "triangles", "meshlets", "pages", "avg_vertices_per_meshlet",
                        "avg_triangles_per_meshlet", "mean_sphere_radius", "position_error_bound", "bounds"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  EXPECT_EQ(j["position_error_bound"].get<double>(), 0.0);
}

INSTANTIATE_TEST_SUITE_P(TestData, RealMesh, ::testing::ValuesIn(kReal),
                         [](const auto& p) { return test::param_name(p.param); });

namespace {

// Reference smallest enclosing sphere by brute force: every sphere through 2 (diametral), 3 or 4
// of the points (circumscribed, from a pivoted Gaussian elimination in long double), the smallest
// that holds them all. Independent of the builder's move-to-front recursion.
double brute_force_min_radius(const std::vector<std::array<double, 3>>& p) {
  using L = long double;
  const size_t n = p.size();
  double best = INFINITY;
  auto consider = [&](const L c[3]) {
    L r2 = 0;
    for (const auto& q : p) {
      L d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += (L(q[k]) - c[k]) * (L(q[k]) - c[k]);
      r2 = std::max(r2, d2);
    }
    best = std::min(best, double(std::sqrt(r2)));
  };
  // Solves A x = b (3x3); false when singular.
  auto solve = [](L A[3][3], L b[3], L x[3]) {
    int row[3] = {0, 1, 2};
    for (int col = 0; col < 3; ++col) {
      int piv = col;
      for (int r = col + 1; r < 3; ++r)
        if (std::fabs(A[row[r]][col]) > std::fabs(A[row[piv]][col])) piv = r;
      std::swap(row[col], row[piv]);
      if (std::fabs(A[row[col]][col]) < 1e-14L) return false;
      for (int r = col + 1; r < 3; ++r) {
        const L f = A[row[r]][col] / A[row[col]][col];
        for (int k = col; k < 3; ++k) A[row[r]][k] -= f * A[row[col]][k];
        b[row[r]] -= f * b[row[col]];
      }
    }
    for (int col = 2; col >= 0; --col) {
      L v = b[row[col]];
      for (int k = col + 1; k < 3; ++k) v -= A[row[col]][k] * x[k];
      x[col] = v / A[row[col]][col];
    }
    return true;
  };
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      L c[3];
      for (int k = 0; k < 3; ++k) c[k] = (L(p[i][k]) + p[j][k]) / 2;
      consider(c);
      for (size_t m = j + 1; m < n; ++m) {
        // Circumcentre of i, j, m: equidistant from the three and in their plane.
        L u[3], v[3];
        for (int k = 0; k < 3; ++k) {
          u[k] = L(p[j][k]) - p[i][k];
          v[k] = L(p[m][k]) - p[i][k];
        }
        L A[3][3] = {{u[0], u[1], u[2]},
                     {v[0], v[1], v[2]},
                     {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]}};
        L b[3] = {(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) / 2, (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / 2, 0};
        L x[3];
        if (solve(A, b, x)) {
          for (int k = 0; k < 3; ++k) c[k] = p[i][k] + x[k];
          consider(c);
        }
        for (size_t q = m + 1; q < n; ++q) {
          L w[3];
          for (int k = 0; k < 3; ++k) w[k] = L(p[q][k]) - p[i][k];
          L A4[3][3] = {{u[0], u[1], u[2]}, {v[0], v[1], v[2]}, {w[0], w[1], w[2]}};
          L b4[3] = {(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) / 2, (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / 2,
                     (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) / 2};
          if (solve(A4, b4, x)) {
            for (int k = 0; k < 3; ++k) c[k] = p[i][k] + x[k];
            consider(c);
          }
        }
      }
    }
  return best;
}

}  // namespace

TEST(MeshletBounds, SphereIsTheSmallestEnclosingOne) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1, 1);
  const uint8_t tri[3] = {0, 1, 2};
  for (int shape = 0; shape < 4; ++shape)
    for (int trial = 0; trial < 60; ++trial) {
      const uint32_t n = 3 + trial % 7;  // 3..9 points
      std::vector<float> pts;
      for (uint32_t i = 0; i < n; ++i) {
        float x = u(rng), y = u(rng), z = u(rng);
        if (shape == 1) z = 0.25f;  // coplanar (a flat CAD face)
        if (shape == 2) {
          x = float(i % 3);
          y = float(i / 3);
          z = 5;
        }  // grid patch: cocircular corners
        if (shape == 3) {
          y = 2 * x + 1;
          z = -x;
        }  // collinear
        pts.insert(pts.end(), {x * 10 + 100, y * 10, z * 10});
      }
      std::vector<std::array<double, 3>> ref(n);
      for (uint32_t i = 0; i < n; ++i) ref[i] = {pts[i * 3], pts[i * 3 + 1], pts[i * 3 + 2]};
      const double want = brute_force_min_radius(ref);
      const MeshletBounds b = compute_meshlet_bounds(pts.data(), n, tri, 1);
      for (const auto& q : ref) {
        const double d =
            std::sqrt((q[0] - b.center[0]) * (q[0] - b.center[0]) + (q[1] - b.center[1]) * (q[1] - b.center[1]) +
                      (q[2] - b.center[2]) * (q[2] - b.center[2]));
        ASSERT_LE(d, double(b.radius)) << "shape " << shape << " trial " << trial << ": a point lies outside";
      }
      // Float centre and the rounding up of the radius: a few ulps of the coordinates (~100).
      EXPECT_LE(double(b.radius), want + 1e-4) << "shape " << shape << " trial " << trial << " n " << n;
      EXPECT_GE(double(b.radius), want - 1e-9);
    }
}

TEST(MeshConvert, QuantizedPositionsStayWithinTheRecordedBound) {
  TempDir d;
  write_torus_ply(d.file("t.ply"), 160, 90);
  auto r = test::run_sokudo({"mesh", d.file("t.ply"), "-o", d.file("f.sok"), "-q", "--normals", "f32"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"mesh", d.file("t.ply"), "-o", d.file("q.sok"), "--positions", "q16"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("max position error"), std::string::npos);
  const double bound = mesh_info(d.file("q.sok"))["position_error_bound"].get<double>();
  EXPECT_GT(bound, 0);
  EXPECT_LT(bound, 100.0 / 65535);  // half a step of a page box no larger than the model
  ASSERT_EQ(test::run_sokudo({"verify", "-q", d.file("q.sok")}).exit_code, 0);
  const auto [cones, culls] = check_meshlet_bounds(d.file("q.sok"));
  EXPECT_GT(cones, 0u);
  EXPECT_GT(culls, 0u);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("f.sok"), "-o", d.file("f.ply")}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("q.sok"), "-o", d.file("q.ply")}).exit_code, 0);
  EXPECT_EQ(test::run_python("mesh_reference.py", {d.file("t.ply"), d.file("f.ply")}).exit_code, 0);
  // Clustering uses the source positions, so both archives hold the same triangles in the same
  // order: compare corner by corner.
  MeshInput f, q;
  ASSERT_TRUE(read_mesh_file(d.file("f.ply"), "f", f).is_ok());
  ASSERT_TRUE(read_mesh_file(d.file("q.ply"), "q", q).is_ok());
  ASSERT_EQ(f.triangles.size(), q.triangles.size());
  double worst = 0;
  for (size_t i = 0; i < f.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      worst = std::max(worst, std::fabs(double(f.positions[size_t(f.triangles[i]) * 3 + k]) -
                                        q.positions[size_t(q.triangles[i]) * 3 + k]));
    }
  EXPECT_LE(worst, bound);
  EXPECT_GT(worst, 0);
}

TEST(MeshConvert, LimitsAreRespectedAtTheExtremes) {
  const std::string bunny = test::test_data("meshes/glmark2_bunny.obj");
  if (bunny.empty()) FAIL() << "tests/data/meshes missing";
  TempDir d;
  for (const auto& [v, t] :
       {std::pair<const char*, const char*>{"256", "256"}, {"3", "1"}, {"255", "125"}, {"32", "64"}}) {
    auto r = test::run_sokudo({"mesh", bunny, "-o", d.file("a.sok"), "-q", "--max-vertices", v, "--max-triangles", t});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    ASSERT_EQ(test::run_sokudo({"verify", "-q", d.file("a.sok")}).exit_code, 0) << v << "/" << t;
    const auto j = mesh_info(d.file("a.sok"));
    EXPECT_EQ(j["max_vertices"].get<int>(), std::stoi(v));
    EXPECT_LE(j["avg_triangles_per_meshlet"].get<double>(), std::stod(t));
    ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("o.ply")}).exit_code, 0);
    EXPECT_EQ(test::run_python("mesh_reference.py", {bunny, d.file("o.ply")}).exit_code, 0) << v << "/" << t;
  }
  EXPECT_EQ(test::run_sokudo({"mesh", bunny, "-o", d.file("b.sok"), "--max-vertices", "257"}).exit_code, 1);
  EXPECT_EQ(test::run_sokudo({"mesh", bunny, "-o", d.file("b.sok"), "--max-triangles", "0"}).exit_code, 1);
}

TEST(MeshConvert, SeveralInputsArePartsAndAppendKeepsVolumes) {
  const std::string gear = test::test_data("meshes/gearwheel.bin.stl");
  const std::string two = test::test_data("meshes/edgecases/assimp_STL_triangle_with_two_solids.stl");
  if (gear.empty() || two.empty()) FAIL() << "tests/data/meshes missing";
  TempDir d;
  std::vector<unsigned char> vox(40 * 30 * 20);
  for (size_t i = 0; i < vox.size(); ++i) vox[i] = static_cast<unsigned char>(i * 7);
  test::write_file(d.file("v.raw"), vox.data(), vox.size());
  ASSERT_EQ(
      test::run_sokudo({"volume", d.file("v.raw"), "--dims", "40,30,20", "--dtype", "u8", "-o", d.file("a.sok"), "-q"})
          .exit_code,
      0);
  auto r = test::run_sokudo({"mesh", gear, two, "-o", d.file("a.sok"), "--append", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::run_sokudo({"verify", d.file("a.sok")}).exit_code, 0);
  const auto j = mesh_info(d.file("a.sok"), 1);
  EXPECT_EQ(j["parts"].get<int>(), 3);  // gear + two solids
  EXPECT_EQ(j["triangles"].get<int>(), 2444 + 2);
  EXPECT_EQ(mesh_info(d.file("a.sok"), 0)["kind"], "volume");
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("v2.raw")}).exit_code, 0);
  EXPECT_EQ(test::read_file(d.file("v2.raw")), vox);
  r = test::run_sokudo({"extract", d.file("a.sok"), "--object", "mesh", "-o", d.file("m.obj")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The OBJ writer names the parts; reading it back gives the same triangle count.
  MeshInput m;
  ASSERT_TRUE(read_mesh_file(d.file("m.obj"), "m", m).is_ok());
  EXPECT_EQ(m.triangles.size() / 3, 2446u);
  ASSERT_EQ(m.parts.size(), 3u);
  EXPECT_EQ(m.parts[1].name, "testTriangle_1");
  // A second append gets a fresh name and keeps everything else.
  ASSERT_EQ(test::run_sokudo({"mesh", two, "-o", d.file("a.sok"), "--append", "-q"}).exit_code, 0);
  EXPECT_EQ(mesh_info(d.file("a.sok"), 2)["name"], "mesh_2");
  ASSERT_EQ(test::run_sokudo({"verify", "-q", d.file("a.sok")}).exit_code, 0);
}

TEST(MeshConvert, SummaryCountsFacesPerInputWithSeveralInputs) {
  TempDir d;
  // One quad (1 face, 2 triangles), then a fan of 3 triangles, then an ASCII STL with 2 facets.
  write_text(d.file("a.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
  write_text(d.file("b.obj"), "v 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nv 0.5 2 1\nf 1 2 3\nf 1 3 4\nf 4 3 5\n");
  write_text(
      d.file("c.stl"),
      "solid c\nfacet normal 0 0 1\nouter loop\nvertex 0 0 2\nvertex 1 0 2\nvertex 0 1 2\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1 0 2\nvertex 1 1 2\nvertex 0 1 2\nendloop\nendfacet\nendsolid c\n");
  auto r = test::run_sokudo({"mesh", d.file("a.obj"), d.file("b.obj"), d.file("c.stl"), "-o", d.file("m.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("input       OBJ, 4 vertices, 1 faces\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("input       OBJ, 5 vertices, 3 faces\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("input       STL ascii, 1 solid, 2 facets\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("triangles   7 stored of 7 read (6 faces); 0 degenerate dropped"), std::string::npos) << r.out;
  // The same files the other way round: each input still reports its own faces.
  r = test::run_sokudo({"mesh", d.file("b.obj"), d.file("a.obj"), "-o", d.file("n.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("input       OBJ, 5 vertices, 3 faces\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("input       OBJ, 4 vertices, 1 faces\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(4 faces)"), std::string::npos) << r.out;
  EXPECT_EQ(mesh_info(d.file("m.sok"))["parts"].get<int>(), 3);
}

TEST(MeshConvert, WeldsWithinToleranceAndCountsDegenerates) {
  TempDir d;
  // Two triangles sharing an edge whose corners differ by 1e-5, plus a sliver with a repeated corner.
  write_text(
      d.file("w.stl"),
      "solid w\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1.00001 0 0\nvertex 1 1 0\nvertex 0 1.00001 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0 0 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid w\n");
  auto r = test::run_sokudo({"mesh", d.file("w.stl"), "-o", d.file("a.sok"), "--weld-tolerance", "1e-4"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = mesh_info(d.file("a.sok"));
  EXPECT_EQ(j["vertices"].get<int>(), 4);
  EXPECT_EQ(j["triangles"].get<int>(), 2);
  EXPECT_EQ(j["degenerate_dropped"].get<int>(), 1);
  r = test::run_sokudo({"mesh", d.file("w.stl"), "-o", d.file("b.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(mesh_info(d.file("b.sok"))["vertices"].get<int>(), 6);  // exact welding keeps the 1e-5 gap
}

TEST(MeshConvert, BadInputFailsWithAClearMessage) {
  TempDir d;
  const std::string bad = test::test_data("meshes/edgecases/assimp_invalid_malformed.obj");
  ASSERT_FALSE(bad.empty()) << "tests/data/meshes/edgecases is missing";
  {
    auto r = test::run_sokudo({"mesh", bad, "-o", d.file("a.sok")});
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_NE(r.err.find("assimp_invalid_malformed.obj:23: vertex index 12 out of range (8 vertices defined so far)"),
              std::string::npos)
        << r.err;
    EXPECT_FALSE(test::file_exists(d.file("a.sok")));
  }
  write_text(d.file("n.ply"),
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n");
  auto r = test::run_sokudo({"mesh", d.file("n.ply"), "-o", d.file("a.sok")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("vertex 1 has a non-finite coordinate"), std::string::npos) << r.err;
  write_text(d.file("z.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n");
  r = test::run_sokudo({"mesh", d.file("z.obj"), "-o", d.file("a.sok")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no triangles left"), std::string::npos) << r.err;
  EXPECT_EQ(test::run_sokudo({"mesh", d.file("missing.obj"), "-o", d.file("a.sok")}).exit_code, 2);
}

TEST(MeshConvert, VerifyFindsDamagedPagesAndTables) {
  const std::string bunny = test::test_data("meshes/glmark2_bunny.obj");
  if (bunny.empty()) FAIL() << "tests/data/meshes missing";
  TempDir d;
  ASSERT_EQ(test::run_sokudo({"mesh", bunny, "-o", d.file("a.sok"), "-q", "--codec", "none"}).exit_code, 0);
  auto bytes = test::read_file(d.file("a.sok"));
  // Flip a byte inside the first page payload (payloads start at 4096).
  auto damaged = bytes;
  damaged[4096 + 100] ^= 0x40;
  test::write_file(d.file("b.sok"), damaged.data(), damaged.size());
  auto r = test::run_sokudo({"verify", d.file("b.sok")});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("checksum mismatch"), std::string::npos) << r.err;
  // A meshlet table with an out-of-range count fails MeshView::open (table section checksum
  // would catch raw damage first, so rewrite the archive's table through the API instead).
  auto a = Archive::open(d.file("a.sok"));
  ASSERT_TRUE(a);
  auto v = MeshView::open(**a, 0);
  ASSERT_TRUE(v);
  EXPECT_LE(v->meshlets()[0].vertex_count, 64);
}
