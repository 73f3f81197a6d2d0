// The mesh readers (OBJ, PLY ascii / binary LE / BE / .gz, STL ascii / binary) and the polygon
// triangulator, on handwritten inputs, handcrafted bad bytes and the real files in tests/data.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <string>

#include "formats/io/mesh_reader.h"
#include "formats/io/polygon_triangulator.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

void write_text(const std::string& path, const std::string& s) { test::write_file(path, s.data(), s.size()); }

MeshInput read_ok(const std::string& path) {
  MeshInput m;
  Status s = read_mesh_file(path, "stem", m);
  EXPECT_TRUE(s.is_ok()) << s.to_string();
  return m;
}

Status read_status(const std::string& path) {
  MeshInput m;
  return read_mesh_file(path, "stem", m);
}

// Sum of triangle vector areas (x2) and of their magnitudes.
void areas(const MeshInput& m, double vec[3], double& total) {
  vec[0] = vec[1] = vec[2] = total = 0;
  for (size_t t = 0; t < m.triangles.size() / 3; ++t) {
    const float* a = &m.positions[size_t(m.triangles[t * 3]) * 3];
    const float* b = &m.positions[size_t(m.triangles[t * 3 + 1]) * 3];
    const float* c = &m.positions[size_t(m.triangles[t * 3 + 2]) * 3];
    const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
    const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    for (int k = 0; k < 3; ++k) vec[k] += n[k];
    total += std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  }
}

// A quad and a triangle with extra properties, written three ways.
const char* kPlyHeader =
    "ply\nformat %s 1.0\ncomment test\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
    "property uchar red\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 2\n"
    "property uchar flags\nproperty list uchar uint vertex_indices\nelement edge 1\nproperty int a\nproperty int "
    "b\nend_header\n";
const float kPlyVerts[5][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5f, 0.5f, 1}};

std::string ply_binary(bool big) {
  char head[600];
  std::snprintf(head, sizeof head, kPlyHeader, big ? "binary_big_endian" : "binary_little_endian");
  std::string s = head;
  auto put = [&](const void* p, size_t n) {
    const auto* b = static_cast<const char*>(p);
    if (big)
      for (size_t i = n; i-- > 0;) s.push_back(b[i]);
    else
      s.append(b, n);
  };
  for (const auto& v : kPlyVerts) {
    for (float c : v) put(&c, 4);
    s.push_back(char(200));
    const float n[3] = {0, 0, 1};
    for (float c : n) put(&c, 4);
  }
  const uint32_t quad[4] = {0, 1, 2, 3}, tri[3] = {0, 1, 4};
  s.push_back(7);
  s.push_back(4);
  for (uint32_t i : quad) put(&i, 4);
  s.push_back(7);
  s.push_back(3);
  for (uint32_t i : tri) put(&i, 4);
  const int32_t edge[2] = {0, 1};
  for (int32_t i : edge) put(&i, 4);
  return s;
}

std::string ply_ascii() {
  char head[600];
  std::snprintf(head, sizeof head, kPlyHeader, "ascii");
  std::string s = head;
  for (const auto& v : kPlyVerts)
    s += std::to_string(v[0]) + " " + std::to_string(v[1]) + " " + std::to_string(v[2]) + " 200 0 0 1\n";
  return s + "7 4 0 1 2 3\n7 3 0 1 4\n0 1\n";
}

}  // namespace

TEST(ObjReader, ReadsNegativeIndicesGroupsAndSlashForms) {
  TempDir d;
  write_text(d.file("a.obj"),
             "# comment\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\ng first\nf 1/1 2/1 3/1\no second\nf -4 -2 -1\n"
             "g third\nf 1/1 3 4\n");
  MeshInput m = read_ok(d.file("a.obj"));
  ASSERT_EQ(m.triangles.size(), 9u);
  EXPECT_EQ(m.triangles[3], 0u);
  EXPECT_EQ(m.triangles[4], 2u);
  EXPECT_EQ(m.triangles[5], 3u);
  ASSERT_EQ(m.parts.size(), 3u);
  EXPECT_EQ(m.parts[0].name, "first");
  EXPECT_EQ(m.parts[1].name, "second");
  EXPECT_EQ(m.parts[2].triangle_count, 1u);
  EXPECT_TRUE(m.normals.empty());
}

TEST(ObjReader, UsesNormalsAndSplitsVerticesByNormal) {
  TempDir d;
  write_text(d.file("n.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 -1\nf 1//1 2//1 3//1\nf 1//2 3//2 2//2");
  MeshInput m = read_ok(d.file("n.obj"));
  EXPECT_EQ(m.positions.size(), 18u);  // 3 positions x 2 normals
  ASSERT_EQ(m.normals.size(), 18u);
  EXPECT_EQ(m.normals[2], 1.f);
  EXPECT_EQ(m.normals[17], -1.f);
}

TEST(ObjReader, RejectsOutOfRangeAndZeroIndicesNamingTheLine) {
  TempDir d;
  write_text(d.file("a.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 4\n");
  Status s = read_status(d.file("a.obj"));
  EXPECT_EQ(s.code(), ErrorCode::kFormat);
  EXPECT_NE(s.message().find("a.obj:4:"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("out of range"), std::string::npos) << s.message();
  write_text(d.file("b.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 0 1 2\n");
  EXPECT_EQ(read_status(d.file("b.obj")).code(), ErrorCode::kFormat);
  write_text(d.file("c.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2\n");
  EXPECT_EQ(read_status(d.file("c.obj")).code(), ErrorCode::kFormat);
  write_text(d.file("d.obj"), "v 0 0 0\nv 1 x 0\n");
  EXPECT_EQ(read_status(d.file("d.obj")).code(), ErrorCode::kFormat);
}

TEST(ObjReader, RejectsNonFiniteCoordinatesNamingTheVertex) {
  TempDir d;
  write_text(d.file("a.obj"), "v 0 0 0\nv 1 nan 0\nv 1 1 0\nf 1 2 3\n");
  Status s = read_status(d.file("a.obj"));
  EXPECT_EQ(s.code(), ErrorCode::kFormat);
  EXPECT_NE(s.message().find("vertex 2"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find(":2:"), std::string::npos) << s.message();
  write_text(d.file("b.obj"), "v 0 0 0\nv 1 0 inf\nv 1 1 0\nf 1 2 3\n");
  EXPECT_EQ(read_status(d.file("b.obj")).code(), ErrorCode::kFormat);
}

TEST(ObjReader, RealEdgeCases) {
  const std::string dir = test::test_data("meshes/edgecases");
  if (dir.empty()) FAIL() << "tests/data/meshes missing";
  // No final line ending: the last face still counts.
  MeshInput box = read_ok(dir + "/assimp_OBJ_box_without_lineending.obj");
  EXPECT_EQ(box.triangles.size() / 3, 12u);
  double vec[3], total;
  areas(box, vec, total);
  EXPECT_NEAR(total / 2, 6.0, 1e-9);  // six unit faces
  // The concave polygon with a bridged hole: 66 corners -> 64 triangles, area kept exactly.
  MeshInput cc = read_ok(dir + "/assimp_OBJ_concave_polygon.obj");
  EXPECT_EQ(cc.triangles.size() / 3, 64u);
  areas(cc, vec, total);
  EXPECT_NEAR(std::fabs(vec[0]) / 2, total / 2, 1e-12) << "triangles overlap or flip";
  EXPECT_NEAR(total / 2, 0.2454965850187, 1e-9);
  // The malformed file fails with its line and cause.
  Status s = read_status(dir + "/assimp_invalid_malformed.obj");
  EXPECT_EQ(s.code(), ErrorCode::kFormat);
  EXPECT_NE(s.message().find("assimp_invalid_malformed.obj:23: vertex index 12 out of range"), std::string::npos)
      << s.message();
}

TEST(PlyReader, AsciiBinaryLittleAndBigEndianAgree) {
  TempDir d;
  write_text(d.file("a.ply"), ply_ascii());
  write_text(d.file("le.ply"), ply_binary(false));
  write_text(d.file("be.ply"), ply_binary(true));
  MeshInput a = read_ok(d.file("a.ply")), le = read_ok(d.file("le.ply")), be = read_ok(d.file("be.ply"));
  EXPECT_EQ(a.triangles.size(), 9u);  // quad -> 2, triangle -> 1
  EXPECT_EQ(a.positions, le.positions);
  EXPECT_EQ(a.positions, be.positions);
  EXPECT_EQ(a.triangles, le.triangles);
  EXPECT_EQ(a.triangles, be.triangles);
  ASSERT_EQ(be.normals.size(), 15u);
  EXPECT_EQ(be.normals[2], 1.f);
}

TEST(PlyReader, ReadsGzipCompressed) {
  TempDir d;
  const std::string s = ply_binary(false);
  gzFile f = gzopen(d.file("a.ply.gz").c_str(), "wb");
  ASSERT_TRUE(f);
  ASSERT_EQ(gzwrite(f, s.data(), unsigned(s.size())), int(s.size()));
  gzclose(f);
  write_text(d.file("a.ply"), s);
  EXPECT_EQ(read_ok(d.file("a.ply.gz")).triangles, read_ok(d.file("a.ply")).triangles);
}

TEST(PlyReader, RejectsTruncatedBadIndexAndNonFinite) {
  TempDir d;
  std::string s = ply_binary(false);
  write_text(d.file("t.ply"), s.substr(0, s.size() - 20));
  Status st = read_status(d.file("t.ply"));
  EXPECT_EQ(st.code(), ErrorCode::kFormat) << st.to_string();
  std::string bad = ply_ascii();
  bad.replace(bad.find("7 3 0 1 4"), 9, "7 3 0 1 9");
  write_text(d.file("i.ply"), bad);
  st = read_status(d.file("i.ply"));
  EXPECT_NE(st.message().find("out of range"), std::string::npos) << st.message();
  std::string nan = ply_ascii();
  nan.replace(nan.find("1.000000 1.000000 0.000000"), 26, "1.000000 nan 0.000000");
  write_text(d.file("n.ply"), nan);
  st = read_status(d.file("n.ply"));
  EXPECT_EQ(st.code(), ErrorCode::kFormat);
  EXPECT_NE(st.message().find("vertex 2"), std::string::npos) << st.message();
  write_text(d.file("h.ply"), "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  EXPECT_EQ(read_status(d.file("h.ply")).code(), ErrorCode::kFormat);
}

TEST(PlyReader, RealFiles) {
  const std::string cube = test::test_data("meshes/edgecases/assimp_PLY_cube_binary.ply");
  const std::string dragon = test::test_data("meshes/dragon_vrip_res2.ply.gz");
  if (cube.empty() || dragon.empty()) FAIL() << "tests/data/meshes missing";
  EXPECT_EQ(read_ok(cube).triangles.size() / 3, 12u);
  MeshInput m = read_ok(dragon);
  EXPECT_EQ(m.positions.size() / 3, 100250u);
  EXPECT_EQ(m.triangles.size() / 3, 202520u);
}

TEST(StlReader, BinaryAndAsciiAgreeAndMarkWeldRanges) {
  TempDir d;
  const float tris[2][9] = {{0, 0, 0, 1, 0, 0, 0, 1, 0}, {1, 0, 0, 1, 1, 0, 0, 1, 0}};
  std::string bin(80, ' ');
  bin.replace(0, 5, "solid");  // binary files often start with "solid" too
  const uint32_t n = 2;
  bin.append(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : tris) {
    const float nrm[3] = {0, 0, 1};
    bin.append(reinterpret_cast<const char*>(nrm), 12);
    bin.append(reinterpret_cast<const char*>(t), 36);
    bin.append(2, '\0');
  }
  write_text(d.file("b.stl"), bin);
  std::string asc = "solid one\n";
  for (const auto& t : tris) {
    asc += "facet normal 0 0 1\n outer loop\n";
    for (int k = 0; k < 3; ++k)
      asc += "  vertex " + std::to_string(t[k * 3]) + " " + std::to_string(t[k * 3 + 1]) + " " +
             std::to_string(t[k * 3 + 2]) + "\n";
    asc += " endloop\nendfacet\n";
  }
  asc += "endsolid one\n";
  write_text(d.file("a.stl"), asc);
  MeshInput b = read_ok(d.file("b.stl")), a = read_ok(d.file("a.stl"));
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.triangles, b.triangles);
  ASSERT_EQ(b.weld_ranges.size(), 1u);
  EXPECT_EQ(b.weld_ranges[0].second, 6u);
  EXPECT_EQ(a.parts[0].name, "one");
  write_text(d.file("t.stl"), bin.substr(0, bin.size() - 10));
  EXPECT_FALSE(read_status(d.file("t.stl")).is_ok());
  write_text(d.file("x.stl"),
             "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid\n");
  Status s = read_status(d.file("x.stl"));
  EXPECT_NE(s.message().find("line 6"), std::string::npos) << s.message();
}

TEST(StlReader, RealFilesAndTwoSolidsAsParts) {
  const std::string two = test::test_data("meshes/edgecases/assimp_STL_triangle_with_two_solids.stl");
  const std::string gear = test::test_data("meshes/gearwheel.bin.stl");
  if (two.empty() || gear.empty()) FAIL() << "tests/data/meshes missing";
  MeshInput m = read_ok(two);
  ASSERT_EQ(m.parts.size(), 2u);
  EXPECT_EQ(m.parts[0].name, "testTriangle_1");
  EXPECT_EQ(m.parts[1].name, "testTriangle_2");
  EXPECT_EQ(read_ok(gear).triangles.size() / 3, 2444u);
}

TEST(PolygonTriangulator, ConcaveAndWeaklySimplePolygonsKeepTheirArea) {
  // An L shape (area 3) and a square with a square hole joined by a bridge (area 16 - 4 = 12).
  const std::vector<float> l = {0, 0, 0, 2, 0, 0, 2, 1, 0, 1, 1, 0, 1, 2, 0, 0, 2, 0};
  std::vector<uint32_t> out;
  const std::vector<uint32_t> lc = {0, 1, 2, 3, 4, 5};
  triangulate_polygon(lc, l.data(), out);
  MeshInput m;
  m.positions = l;
  m.triangles = out;
  double vec[3], total;
  areas(m, vec, total);
  EXPECT_EQ(out.size(), 12u);
  EXPECT_NEAR(total / 2, 3.0, 1e-12);
  EXPECT_NEAR(vec[2] / 2, 3.0, 1e-12);
  const std::vector<float> h = {0, 0, 0, 4, 0, 0, 4, 4, 0, 0, 4, 0, 1, 1, 0, 1, 3, 0, 3, 3, 0, 3, 1, 0};
  // outer CCW 0 1 2 3, bridge 0 -> 4, hole clockwise 4 5 6 7, back 4 -> 0
  const std::vector<uint32_t> hc = {0, 1, 2, 3, 0, 4, 5, 6, 7, 4};
  out.clear();
  triangulate_polygon(hc, h.data(), out);
  m.positions = h;
  m.triangles = out;
  areas(m, vec, total);
  EXPECT_NEAR(total / 2, 12.0, 1e-12);
  EXPECT_NEAR(vec[2] / 2, 12.0, 1e-12);
  // Winding is kept: the same polygon given clockwise yields negative vector area.
  const std::vector<uint32_t> rev = {5, 4, 3, 2, 1, 0};
  out.clear();
  triangulate_polygon(rev, l.data(), out);
  m.positions = l;
  m.triangles = out;
  areas(m, vec, total);
  EXPECT_NEAR(vec[2] / 2, -3.0, 1e-12);
}
