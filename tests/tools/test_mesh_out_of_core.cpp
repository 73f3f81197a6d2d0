// sokudo mesh --memory / --cell-triangles (tools/mesh_out_of_core.h) against the mesh held whole,
// through the built binary: the same triangles with the same normals (a multiset of corner
// positions and f32 normals, per part) on real STL, PLY and OBJ files and on generated ones with
// creases, degenerate facets, PLY vertices of equal position kept apart and PLY normals, cut into cells small enough
// that many facets cross cell borders; the same degenerate count; meshlet spheres holding their vertices; meshlet
// figures within 1% at a realistic cell size; the same bytes on one thread; nothing left beside the output; the
// refusals named.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>

#include "formats/archive/archive_reader.h"
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "tests/support/test_support.h"
#include "tools/mesh_out_of_core.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

using Facet = std::array<float, 9>;
// A decoded triangle: part, then three corners of position and normal (bit patterns), rotated so
// the smallest corner comes first (winding kept).
using Corner = std::array<uint32_t, 6>;
using Triangle = std::pair<uint32_t, std::array<Corner, 3>>;

void write_stl(const std::string& path, const std::vector<Facet>& facets) {
  std::string s(80, ' ');
  const uint32_t n = uint32_t(facets.size());
  s.append(reinterpret_cast<const char*>(&n), 4);
  for (const auto& f : facets) {
    s.append(12, '\0');
    s.append(reinterpret_cast<const char*>(f.data()), 36);
    s.append(2, '\0');
  }
  test::write_file(path, s.data(), s.size());
}

// A torus of square cross-section twisted once around the ring (sharp creases along four
// spiralling edges), nu x 4 x nv quads; every 97th facet is made degenerate (a repeated corner)
// and every 89th zero-area (collinear corners).
std::vector<Facet> twisted_torus(uint32_t nu, uint32_t nv) {
  auto point = [&](uint32_t i, uint32_t side, uint32_t j) {
    const double u = 2 * M_PI * (i % nu) / nu, t = (side + double(j) / nv) * M_PI / 2 + u / 4;
    // the square's edge, parametrised by t in quarter turns, turned by u / 4
    const double q = std::fmod(t, M_PI / 2) / (M_PI / 2) * 2 - 1, a = std::floor(t / (M_PI / 2)) * M_PI / 2;
    const double x0 = 1, y0 = q, c = std::cos(a + u / 4), s = std::sin(a + u / 4);
    const double r = 3 + 0.5 * (x0 * c - y0 * s), z = 0.5 * (x0 * s + y0 * c);
    return std::array<float, 3>{float(r * std::cos(u)), float(r * std::sin(u)), float(z)};
  };
  std::vector<Facet> out;
  for (uint32_t i = 0; i < nu; ++i)
    for (uint32_t side = 0; side < 4; ++side)
      for (uint32_t j = 0; j < nv; ++j) {
        const auto a = point(i, side, j), b = point(i + 1, side, j), c = point(i + 1, side, j + 1),
                   d = point(i, side, j + 1);
        for (const auto& tri : {std::array{a, b, c}, std::array{a, c, d}}) {
          Facet f;
          for (int k = 0; k < 3; ++k) std::memcpy(&f[k * 3], tri[k].data(), 12);
          if (out.size() % 97 == 5) std::memcpy(&f[6], &f[0], 12);
          if (out.size() % 89 == 7)
            for (int x = 0; x < 3; ++x) f[6 + x] = 0.5f * (f[x] + f[3 + x]);
          out.push_back(f);
        }
      }
  return out;
}

// A smooth round torus, nu x nv quads.
std::vector<Facet> round_torus(uint32_t nu, uint32_t nv) {
  auto point = [&](uint32_t i, uint32_t j) {
    const double u = 2 * M_PI * (i % nu) / nu, v = 2 * M_PI * (j % nv) / nv;
    return std::array<float, 3>{float((3 + std::cos(v)) * std::cos(u)), float((3 + std::cos(v)) * std::sin(u)),
                                float(std::sin(v))};
  };
  std::vector<Facet> out;
  for (uint32_t i = 0; i < nu; ++i)
    for (uint32_t j = 0; j < nv; ++j) {
      const auto a = point(i, j), b = point(i + 1, j), c = point(i + 1, j + 1), d = point(i, j + 1);
      for (const auto& tri : {std::array{a, b, c}, std::array{a, c, d}}) {
        Facet f;
        for (int k = 0; k < 3; ++k) std::memcpy(&f[k * 3], tri[k].data(), 12);
        out.push_back(f);
      }
    }
  return out;
}

// A round torus as an indexed binary PLY: a vertex per grid point, the ring's seam duplicated
// (vertices of equal position that the file keeps apart, so each side's normals are its own);
// with vertex normals when asked.
void write_torus_ply(const std::string& path, uint32_t nu, uint32_t nv, bool normals) {
  const std::vector<Facet> facets = round_torus(nu, nv);
  std::vector<float> verts;
  std::vector<int32_t> faces;
  std::map<std::pair<std::array<float, 3>, bool>, int32_t> index;
  for (size_t f = 0; f < facets.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      std::array<float, 3> p;
      std::memcpy(p.data(), &facets[f][k * 3], 12);
      const bool seam = f < 2 * nv && p[1] == 0 && p[0] > 0;  // the first ring's copy of the seam
      const auto [it, fresh] = index.try_emplace({p, seam}, int32_t(verts.size() / (normals ? 6 : 3)));
      if (fresh) {
        verts.insert(verts.end(), p.begin(), p.end());
        const double l = std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1]);
        if (normals) verts.insert(verts.end(), {float(p[0] / l), float(p[1] / l), 0.f});
      }
      faces.push_back(it->second);
    }
  const size_t nverts = verts.size() / (normals ? 6 : 3);
  std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(nverts) +
                  "\nproperty float x\nproperty float y\nproperty float z\n" +
                  (normals ? "property float nx\nproperty float ny\nproperty float nz\n" : "") + "element face " +
                  std::to_string(facets.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  s.append(reinterpret_cast<const char*>(verts.data()), verts.size() * 4);
  for (size_t f = 0; f < facets.size(); ++f) {
    s.push_back(3);
    s.append(reinterpret_cast<const char*>(&faces[f * 3]), 12);
  }
  test::write_file(path, s.data(), s.size());
}

// A round torus as an OBJ of nu x nv quads on one grid of vertices, its first half of the ring in
// group "a" and the rest in "b", so the two groups share the vertices of two rings; with a vn per
// vertex (f v//vn) when asked.
void write_torus_obj(const std::string& path, uint32_t nu, uint32_t nv, bool normals) {
  std::string s = "# two groups sharing two rings of vertices\n";
  const double R = 3, r = 1, pi = 3.14159265358979323846;
  char line[160];
  for (uint32_t i = 0; i < nu; ++i)
    for (uint32_t j = 0; j < nv; ++j) {
      const double u = 2 * pi * i / nu, v = 2 * pi * j / nv;
      const double n[3] = {std::cos(v) * std::cos(u), std::cos(v) * std::sin(u), std::sin(v)};
      std::snprintf(line, sizeof line, "v %.6f %.6f %.6f\n", R * std::cos(u) + r * n[0], R * std::sin(u) + r * n[1],
                    r * n[2]);
      s += line;
      if (normals) {
        std::snprintf(line, sizeof line, "vn %.6f %.6f %.6f\n", n[0], n[1], n[2]);
        s += line;
      }
    }
  for (uint32_t i = 0; i < nu; ++i) {
    if (i == 0 || i == nu / 2) s += i == 0 ? "g a\n" : "g b\n";
    for (uint32_t j = 0; j < nv; ++j) {
      const uint32_t c[4] = {i * nv + j, ((i + 1) % nu) * nv + j, ((i + 1) % nu) * nv + (j + 1) % nv,
                             i * nv + (j + 1) % nv};
      s += "f";
      for (uint32_t k : c) s += " " + std::to_string(k + 1) + (normals ? "//" + std::to_string(k + 1) : "");
      s += "\n";
    }
  }
  test::write_file(path, s.data(), s.size());
}

// Every triangle of the archive's mesh, sorted; also checks that each meshlet's sphere holds its
// decoded vertices.
void decode_triangles(const std::string& archive, std::vector<Triangle>& out) {
  auto a = Archive::open(archive);
  ASSERT_TRUE(a) << a.status().to_string();
  auto obj = (*a)->default_object(uint32_t(sok::ObjectKind::kMesh), "");
  ASSERT_TRUE(obj);
  auto v = MeshView::open(**a, *obj);
  ASSERT_TRUE(v) << v.status().to_string();
  for (uint32_t pg = 0; pg < v->pages().size(); ++pg) {
    DecodedPage page;
    ASSERT_TRUE(v->decode_page(pg, page).is_ok());
    const auto& rec = v->pages()[pg];
    for (uint32_t m = rec.first_meshlet; m < rec.first_meshlet + rec.meshlet_count; ++m) {
      const auto& ml = v->meshlets()[m];
      const uint8_t* t = page.indices() + size_t(ml.triangle_offset) * 3;
      for (uint32_t i = 0; i < ml.triangle_count; ++i) {
        std::array<Corner, 3> c;
        for (int k = 0; k < 3; ++k) {
          float p[6];
          page.position(ml.vertex_offset + t[i * 3 + k], p);
          page.normal(ml.vertex_offset + t[i * 3 + k], p + 3);
          std::memcpy(c[k].data(), p, sizeof p);
          double d2 = 0;
          for (int x = 0; x < 3; ++x) d2 += (double(p[x]) - ml.center[x]) * (double(p[x]) - ml.center[x]);
          ASSERT_LE(std::sqrt(d2), double(ml.radius)) << archive << ": meshlet " << m << " misses a vertex";
        }
        std::rotate(c.begin(), std::min_element(c.begin(), c.end()), c.end());
        out.push_back({ml.part, c});
      }
    }
  }
  std::sort(out.begin(), out.end());
}

nlohmann::json mesh_info(const std::string& archive) {
  auto r = test::run_sokudo({"info", "--json", archive});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out)["objects"][0];
}

uint64_t summary_number(const std::string& out, const std::string& before) {
  const auto at = out.find(before);
  return at == std::string::npos ? 0 : std::stoull(out.substr(at + before.size()));
}

// Converts `inputs` whole and in cells of `cell` triangles (f32 normals, so normals compare
// exactly) and expects the same triangles; returns the out-of-core run's summary.
std::string expect_same_triangles(const std::vector<std::string>& inputs, const std::string& cell, TempDir& d) {
  std::vector<std::string> whole = {"mesh"}, cells = {"mesh"};
  for (const auto& i : inputs) {
    whole.push_back(i);
    cells.push_back(i);
  }
  for (const char* o : {"--normals", "f32", "-o"}) {
    whole.push_back(o);
    cells.push_back(o);
  }
  whole.push_back(d.file("whole.sok"));
  cells.insert(cells.end(), {d.file("cells.sok"), "--cell-triangles", cell});
  auto r = test::run_sokudo(whole);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  auto rc = test::run_sokudo(cells);
  EXPECT_EQ(rc.exit_code, 0) << rc.err;
  EXPECT_EQ(summary_number(r.out, "read ("), summary_number(rc.out, "read ("));
  EXPECT_EQ(summary_number(r.out, "faces); "), summary_number(rc.out, "faces); ")) << "degenerate counts differ";
  std::vector<Triangle> a, b;
  decode_triangles(d.file("whole.sok"), a);
  decode_triangles(d.file("cells.sok"), b);
  EXPECT_EQ(a.size(), b.size());
  EXPECT_TRUE(a == b) << "the out-of-core triangles (positions, normals, parts) differ from the whole mesh's";
  EXPECT_EQ(test::run_sokudo({"verify", d.file("cells.sok")}).exit_code, 0);
  return rc.out;
}

}  // namespace

class OutOfCoreRealMesh : public ::testing::TestWithParam<const char*> {};

TEST_P(OutOfCoreRealMesh, HoldsTheSameTrianglesAndNormalsAsTheWholeMesh) {
  const std::string src = test::test_data(std::string("meshes/") + GetParam());
  if (src.empty()) FAIL() << "tests/data/meshes missing";
  TempDir d;
  const std::string out = expect_same_triangles({src}, "300", d);
  const std::string name = GetParam();
  if (name.find("two_solids") == std::string::npos && name.find("cube") == std::string::npos) {
    EXPECT_GT(summary_number(out, "out of core "), 1u) << out;
    EXPECT_GT(summary_number(out, "triangles), "), 0u) << "no facet crossed a cell border: " << out;
  }
}

INSTANTIATE_TEST_SUITE_P(TestData, OutOfCoreRealMesh,
                         ::testing::Values("gearwheel.bin.stl", "prusa_M3x10_screw.stl", "dragon_vrip_res2.ply.gz",
                                           "glmark2_bunny.obj", "edgecases/assimp_PLY_cube_binary.ply",
                                           "edgecases/assimp_STL_Spider_ascii.stl",
                                           "edgecases/assimp_STL_triangle_with_two_solids.stl"),
                         [](const auto& p) { return test::param_name(p.param); });

TEST(OutOfCoreMesh, CreasesDegenerateFacetsAndSeveralInputsMatchTheWholeMesh) {
  TempDir d;
  write_stl(d.file("torus.stl"), twisted_torus(60, 6));
  write_stl(d.file("small.stl"), twisted_torus(17, 2));
  const std::string out = expect_same_triangles({d.file("torus.stl"), d.file("small.stl")}, "200", d);
  EXPECT_GT(summary_number(out, "faces); "), 20u) << "the degenerate facets were not generated";
  EXPECT_GT(summary_number(out, "out of core "), 10u) << out;
  EXPECT_EQ(mesh_info(d.file("cells.sok"))["parts"], 2);
  // Split crease vertices: the twisted square section's edges.
  EXPECT_GT(mesh_info(d.file("whole.sok"))["split_vertices"].get<uint64_t>(), 100u);
}

TEST(OutOfCoreMesh, IndexedPlyKeepsItsVerticesApartAndItsNormals) {
  TempDir d;
  write_torus_ply(d.file("plain.ply"), 60, 24, false);
  write_torus_ply(d.file("normals.ply"), 40, 20, true);
  // Beside an STL: a layout with vertex numbers and normals, STL cells welded by position.
  write_stl(d.file("torus.stl"), twisted_torus(30, 4));
  const std::string out =
      expect_same_triangles({d.file("plain.ply"), d.file("normals.ply"), d.file("torus.stl")}, "250", d);
  EXPECT_GT(summary_number(out, "out of core "), 10u) << out;
  EXPECT_EQ(mesh_info(d.file("cells.sok"))["parts"], 3);
  // The seam's 24 duplicated vertices are kept apart (a smooth torus splits nothing else).
  EXPECT_EQ(mesh_info(d.file("whole.sok"))["part_list"][0]["vertices"], 61 * 24);
  TempDir e;
  expect_same_triangles({d.file("normals.ply")}, "250", e);
  EXPECT_EQ(mesh_info(e.file("cells.sok"))["normal_source"], "file");
}

// OBJ groups that share vertices convert out of core where the file gives every corner's normal
// (nothing to average across groups); quads triangulated as in the whole read.
TEST(OutOfCoreMesh, ObjGroupsSharingVerticesKeepTheFileNormals) {
  TempDir d;
  write_torus_obj(d.file("torus.obj"), 48, 16, true);
  const std::string out = expect_same_triangles({d.file("torus.obj")}, "150", d);
  EXPECT_GT(summary_number(out, "out of core "), 4u) << out;
  EXPECT_EQ(mesh_info(d.file("cells.sok"))["parts"], 2);
  EXPECT_EQ(mesh_info(d.file("cells.sok"))["normal_source"], "file");
  EXPECT_EQ(mesh_info(d.file("whole.sok"))["triangles"], 48 * 16 * 2);
}

TEST(OutOfCoreMesh, MeshletsStayWithinOnePercentAtARealisticCellSize) {
  TempDir d;
  write_stl(d.file("torus.stl"), twisted_torus(900, 60));  // 432,000 facets
  auto r = test::run_sokudo({"mesh", d.file("torus.stl"), "-o", d.file("whole.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"mesh", d.file("torus.stl"), "-o", d.file("cells.sok"), "--cell-triangles", "100000"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GE(summary_number(r.out, "out of core "), 4u) << r.out;
  const auto w = mesh_info(d.file("whole.sok")), c = mesh_info(d.file("cells.sok"));
  const double tpm = c["avg_triangles_per_meshlet"].get<double>() / w["avg_triangles_per_meshlet"].get<double>();
  const double rad = c["mean_sphere_radius"].get<double>() / w["mean_sphere_radius"].get<double>();
  std::printf("[figure] triangles per meshlet %.4fx, mean radius %.4fx of the whole mesh's\n", tpm, rad);
  EXPECT_NEAR(tpm, 1.0, 0.01);
  EXPECT_NEAR(rad, 1.0, 0.01);
  // The same archive on one thread.
  r = test::run_sokudo(
      {"mesh", d.file("torus.stl"), "-o", d.file("one.sok"), "-q", "--cell-triangles", "100000", "--threads", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(test::read_file(d.file("one.sok")) == test::read_file(d.file("cells.sok"))) << "differs on one thread";
  // The scratch file was unlinked: only the archives are left.
  size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(d.path())) files += e.path().extension() != ".stl";
  EXPECT_EQ(files, 3u);
}

TEST(OutOfCoreMesh, RefusesWhatItCannotStreamWithAClearMessage) {
  TempDir d;
  // OBJ groups sharing vertices whose normals the converter computes (none in the file, or
  // --recompute-normals): the whole mesh averages them over both groups, a group's cells cannot.
  write_torus_obj(d.file("plain.obj"), 24, 8, false);
  write_torus_obj(d.file("normals.obj"), 24, 8, true);
  // {the file named, then the command's inputs and flags}: the one refused may follow one that converts.
  const std::string plain = d.file("plain.obj"), normals = d.file("normals.obj");
  for (const auto& args : std::vector<std::vector<std::string>>{
           {plain, plain}, {plain, normals, plain}, {normals, normals, "--recompute-normals"}}) {
    std::vector<std::string> cmd = {"mesh", "-o", d.file("a.sok"), "--memory", "256"};
    cmd.insert(cmd.end(), args.begin() + 1, args.end());
    auto r = test::run_sokudo(cmd);
    EXPECT_EQ(r.exit_code, 2) << r.err;  // the input's
    EXPECT_NE(r.err.find(args[0] + ": groups that share vertices, with normals to compute"), std::string::npos)
        << r.err;
    EXPECT_FALSE(std::filesystem::exists(d.file("a.sok")));
  }
  auto r = test::run_sokudo({"mesh", d.file("plain.obj"), "-o", d.file("a.sok")});
  EXPECT_EQ(r.exit_code, 0) << "held whole, it converts: " << r.err;
  std::filesystem::remove(d.file("a.sok"));
  write_stl(d.file("t.stl"), twisted_torus(8, 2));
  r = test::run_sokudo({"mesh", d.file("t.stl"), "-o", d.file("a.sok"), "--memory", "256", "--weld-tolerance", "0.1"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("welds bitwise only"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(d.file("a.sok")));
}

TEST(OutOfCoreMesh, GoesOutOfCoreOnItsOwnOnlyWhenTheWholeMeshWouldNotFit) {
  TempDir d;
  write_stl(d.file("t.stl"), twisted_torus(40, 4));  // 1280 facets, 64,084 bytes
  const WholeMeshEstimate e = estimate_whole_mesh({d.file("t.stl")});
  EXPECT_TRUE(e.streams);
  EXPECT_EQ(e.bytes, uint64_t(64084 * 64.0 / 50));
  EXPECT_EQ(automatic_mesh_memory(e, 4 * e.bytes), 0u) << "fits in half the memory: held whole";
  const uint64_t small = 1ull << 30;  // a machine where it would take more than half
  EXPECT_EQ(automatic_mesh_memory({small, true}, small), small / 4);
  EXPECT_EQ(automatic_mesh_memory({small, false}, small), 0u) << "an OBJ among the inputs cannot stream";
  const std::string obj = test::test_data("meshes/glmark2_bunny.obj");
  if (obj.empty()) FAIL() << "tests/data/meshes missing";
  EXPECT_FALSE(estimate_whole_mesh({d.file("t.stl"), obj}).streams);
}
