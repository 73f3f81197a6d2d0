// OpenVDB input and output through the built CLI. References come from OpenVDB itself, read
// here voxel by voxel with a ValueAccessor (independent of the reader's copyToDense), and
// from Debian's vdb_print, a real client of .vdb files.
#include <gtest/gtest.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cstring>
#include <ostream>
#include <string>
#include <vector>

#include "tests/support/test_support.h"

using sokudo::test::TempDir;
namespace test = sokudo::test;

namespace {

struct Init {
  Init() { openvdb::initialize(); }
};
const Init init;

template <typename GridT>
typename GridT::Ptr read_grid(const std::string& path, const std::string& name = "") {
  openvdb::io::File f(path);
  f.open();
  openvdb::GridBase::Ptr g = name.empty() ? f.getGrids()->front() : f.readGrid(name);
  f.close();
  return openvdb::gridPtrCast<GridT>(g);
}

// The grid's values over its active bounding box, x fastest.
template <typename GridT>
std::vector<typename GridT::ValueType> dense_by_accessor(const GridT& g, openvdb::CoordBBox box) {
  std::vector<typename GridT::ValueType> v;
  v.reserve(box.volume());
  auto acc = g.getConstAccessor();
  for (int z = box.min().z(); z <= box.max().z(); ++z)
    for (int y = box.min().y(); y <= box.max().y(); ++y)
      for (int x = box.min().x(); x <= box.max().x(); ++x) v.push_back(acc.getValue(openvdb::Coord(x, y, z)));
  return v;
}

template <typename T>
std::vector<T> read_values(const std::string& path) {
  const auto bytes = test::read_file(path);
  std::vector<T> v(bytes.size() / sizeof(T));
  std::memcpy(v.data(), bytes.data(), v.size() * sizeof(T));
  return v;
}

bool have_vdb_print() { return test::run_command("command -v vdb_print").exit_code == 0; }

void write_grids(const std::string& path, const openvdb::GridPtrVec& grids) {
  openvdb::io::File f(path);
  f.write(grids);
  f.close();
}

openvdb::FloatGrid::Ptr box_grid(const char* name, float bg, float value, openvdb::Coord lo, openvdb::Coord hi) {
  auto g = openvdb::FloatGrid::create(bg);
  g->setName(name);
  auto acc = g->getAccessor();
  for (int z = lo.z(); z <= hi.z(); ++z)
    for (int y = lo.y(); y <= hi.y(); ++y)
      for (int x = lo.x(); x <= hi.x(); ++x) acc.setValue(openvdb::Coord(x, y, z), value + 0.001f * float(x + y + z));
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  return g;
}

// A shared-data file as a test parameter. Printed without quotes: ctest drops the environment
// of tests whose generated names contain quotes.
struct DataFile {
  const char* path;
};
void PrintTo(const DataFile& f, std::ostream* os) { *os << f.path; }

}  // namespace

class VdbRealFile : public ::testing::TestWithParam<DataFile> {};

// Background voxels become empty bricks and read back as the background exactly; a level set's
// inside (-background, inactive) becomes constant bricks, also exact.
TEST_P(VdbRealFile, ExtractsTheDenseActiveBoxExactly) {
  const std::string in = test::shared_data(GetParam().path);
  if (in.empty()) GTEST_SKIP() << "../shared/data/" << GetParam().path << " is missing";
  TempDir d;
  auto r = test::run_sokudo({"volume", in, "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")}).exit_code, 0);
  auto src = read_grid<openvdb::FloatGrid>(in);
  ASSERT_TRUE(src);
  const auto box = src->evalActiveVoxelBoundingBox();
  const auto ref = dense_by_accessor(*src, box);
  const auto got = read_values<float>(d.file("out.raw"));
  ASSERT_EQ(got.size(), ref.size());
  size_t bad = 0;
  for (size_t i = 0; i < ref.size(); ++i) bad += std::memcmp(&got[i], &ref[i], 4) != 0;
  EXPECT_EQ(bad, 0u) << "voxels differing from the source grid";
}

TEST_P(VdbRealFile, ExtractToVdbKeepsActiveValuesAndOpensInVdbPrint) {
  const std::string in = test::shared_data(GetParam().path);
  if (in.empty()) GTEST_SKIP() << "../shared/data/" << GetParam().path << " is missing";
  TempDir d;
  ASSERT_EQ(test::run_sokudo({"volume", in, "-o", d.file("a.sok"), "-q"}).exit_code, 0);
  auto r = test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.vdb")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto src = read_grid<openvdb::FloatGrid>(in);
  auto out = read_grid<openvdb::FloatGrid>(d.file("out.vdb"), "density");
  ASSERT_TRUE(src && out);
  const openvdb::Coord lo = src->evalActiveVoxelBoundingBox().min();
  EXPECT_EQ(out->background(), src->background());
  // Same world position for every voxel.
  const auto ws = src->indexToWorld(lo), wo = out->indexToWorld(openvdb::Coord(0));
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(ws[a], wo[a], 1e-9 * std::max(1.0, std::abs(ws[a])));
  EXPECT_NEAR(src->voxelSize()[0], out->voxelSize()[0], 1e-12);
  auto acc = out->getConstAccessor();
  size_t missing = 0, differing = 0;
  for (auto it = src->cbeginValueOn(); it; ++it) {
    openvdb::CoordBBox b;
    it.getBoundingBox(b);
    for (auto c = b.begin(); c; ++c) {
      const openvdb::Coord o = *c - lo;
      missing += !acc.isValueOn(o);
      differing += acc.getValue(o) != *it;
    }
  }
  EXPECT_EQ(missing, 0u);
  EXPECT_EQ(differing, 0u);
  EXPECT_EQ(out->activeVoxelCount(), src->activeVoxelCount());
  if (!have_vdb_print()) GTEST_SKIP() << "vdb_print is not on PATH";
  r = test::run_command("vdb_print -l " + test::shell_quote(d.file("out.vdb")));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("density"), std::string::npos) << r.out;
}

INSTANTIATE_TEST_SUITE_P(SharedData, VdbRealFile, ::testing::Values(DataFile{"vdb/bunny_ls_d256_zip.vdb"}, DataFile{"vdb/dragon_fog_d256.vdb"}),
                         [](const auto& p) { return std::string(p.param.path).find("bunny") != std::string::npos ? "bunny_level_set" : "dragon_fog"; });

TEST(VdbGrids, DefaultIsTheFirstFloatGridAndGridPicksByName) {
  TempDir d;
  auto vel = openvdb::Vec3SGrid::create();
  vel->setName("vel");
  vel->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 0, 0));
  write_grids(d.file("m.vdb"), {vel, box_grid("first", 0, 1, {0, 0, 0}, {9, 4, 3}), box_grid("second", 0, 2, {-5, 3, 7}, {20, 13, 40})});
  auto r = test::run_sokudo({"volume", d.file("m.vdb"), "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("a.raw")}).exit_code, 0);
  auto first = read_grid<openvdb::FloatGrid>(d.file("m.vdb"), "first");
  EXPECT_EQ(read_values<float>(d.file("a.raw")), dense_by_accessor(*first, first->evalActiveVoxelBoundingBox()));

  r = test::run_sokudo({"volume", d.file("m.vdb"), "--grid", "second", "-o", d.file("b.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::run_sokudo({"extract", d.file("b.sok"), "-o", d.file("b.raw")}).exit_code, 0);
  auto second = read_grid<openvdb::FloatGrid>(d.file("m.vdb"), "second");
  EXPECT_EQ(read_values<float>(d.file("b.raw")), dense_by_accessor(*second, second->evalActiveVoxelBoundingBox()));
}

TEST(VdbGrids, MissingGridIsAnErrorListingTheGrids) {
  TempDir d;
  write_grids(d.file("m.vdb"), {box_grid("first", 0, 1, {0, 0, 0}, {3, 3, 3}), box_grid("second", 0, 2, {0, 0, 0}, {3, 3, 3})});
  auto r = test::run_sokudo({"volume", d.file("m.vdb"), "--grid", "nope", "-o", d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2);
  for (const char* s : {"m.vdb", "'nope'", "'first'", "'second'"}) EXPECT_NE(r.err.find(s), std::string::npos) << s << " in " << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"m.vdb"});
}

TEST(VdbGrids, NonFloatGridIsRefused) {
  TempDir d;
  auto vel = openvdb::Vec3SGrid::create();
  vel->setName("vel");
  vel->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 0, 0));
  write_grids(d.file("v.vdb"), {vel});
  auto r = test::run_sokudo({"volume", d.file("v.vdb"), "-o", d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no float or double grid"), std::string::npos) << r.err;
  write_grids(d.file("w.vdb"), {vel, box_grid("f", 0, 1, {0, 0, 0}, {3, 3, 3})});
  r = test::run_sokudo({"volume", d.file("w.vdb"), "--grid", "vel", "-o", d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("only float and double"), std::string::npos) << r.err;
}

TEST(VdbGrids, DoubleGridRoundTripsAsF64) {
  TempDir d;
  auto g = openvdb::DoubleGrid::create(-1.0);
  g->setName("d");
  auto acc = g->getAccessor();
  for (int z = 0; z < 40; ++z)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 70; ++x)
        if ((x + y + z) % 3) acc.setValue(openvdb::Coord(x, y, z), 1.0 / double(1 + x + 3 * y + 7 * z));
  write_grids(d.file("d.vdb"), {g});
  ASSERT_EQ(test::run_sokudo({"volume", d.file("d.vdb"), "-o", d.file("a.sok"), "-q"}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("a.raw")}).exit_code, 0);
  EXPECT_EQ(read_values<double>(d.file("a.raw")), dense_by_accessor(*g, g->evalActiveVoxelBoundingBox()));
}

TEST(VdbGrids, NotAVdbFileIsAnInputError) {
  TempDir d;
  test::write_file(d.file("x.vdb"), "not a vdb file at all", 21);
  auto r = test::run_sokudo({"volume", d.file("x.vdb"), "-o", d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("x.vdb"), std::string::npos) << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"x.vdb"});
}

// Lengths and offsets that run past the end, and files cut inside the header, metadata or grid
// descriptors, are refused before libopenvdb reads them (it would allocate by them, or use a
// length it failed to read); the valid file itself still converts.
TEST(VdbGrids, HostileLengthsOffsetsAndTruncationAreRefusedBeforeOpenVdbReadsThem) {
  TempDir d;
  write_grids(d.file("ok.vdb"), {box_grid("first", 0, 1, {0, 0, 0}, {5, 4, 3}), box_grid("second", 0, 2, {0, 0, 0}, {3, 3, 3})});
  ASSERT_EQ(test::run_sokudo({"volume", d.file("ok.vdb"), "-o", d.file("ok.sok"), "-q"}).exit_code, 0);
  const auto good = test::read_file(d.file("ok.vdb"));
  // The first grid's name length sits after the header (8 + 4 + 8 + 1 + 36 bytes), the file's
  // metadata count (4) and the grid count (4), when the file has no metadata.
  uint32_t meta_count;
  std::memcpy(&meta_count, &good[57], 4);
  ASSERT_EQ(meta_count, 0u);
  const size_t name_len_at = 57 + 4 + 4;
  const auto refused = [&](const std::vector<unsigned char>& bytes, const std::string& needle, const std::string& what) {
    test::write_file(d.file("bad.vdb"), bytes.data(), bytes.size());
    auto r = test::run_sokudo({"volume", d.file("bad.vdb"), "-o", d.file("bad.sok"), "-q"});
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    EXPECT_NE(r.err.find("bad.vdb"), std::string::npos) << what << ": " << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << what << ": " << r.err;
    EXPECT_FALSE(test::file_exists(d.file("bad.sok"))) << what;
  };
  auto b = good;
  const uint32_t huge = 0xb0000000u;
  std::memcpy(&b[name_len_at], &huge, 4);
  refused(b, "grid 0 name of 2952790016 bytes", "grid name length");
  // The grid position (after name, type name and the empty instance parent name) past the end.
  uint32_t name_len, type_len;
  std::memcpy(&name_len, &good[name_len_at], 4);
  std::memcpy(&type_len, &good[name_len_at + 4 + name_len], 4);
  const size_t offsets_at = name_len_at + 4 + name_len + 4 + type_len + 4;
  b = good;
  const uint64_t far = uint64_t(1) << 40;
  std::memcpy(&b[offsets_at], &far, 8);
  refused(b, "grid 0 offsets", "grid position past the end");
  // Truncation anywhere up to the first grid's transform.
  for (size_t cut : {size_t(10), size_t(40), name_len_at + 2, offsets_at + 3, offsets_at + 30, offsets_at + 60}) {
    std::vector<unsigned char> t(good.begin(), good.begin() + std::min(cut, good.size()));
    refused(t, "not a valid OpenVDB file", "cut at " + std::to_string(cut));
  }
}
