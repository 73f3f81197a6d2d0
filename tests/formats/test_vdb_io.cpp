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
  const std::string in = test::test_data(GetParam().path);
  if (in.empty()) FAIL() << "tests/data/" << GetParam().path << " is missing";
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
  const std::string in = test::test_data(GetParam().path);
  if (in.empty()) FAIL() << "tests/data/" << GetParam().path << " is missing";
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
  ASSERT_TRUE(have_vdb_print()) << "vdb_print is not on PATH (libopenvdb-tools: run scripts/setup)";
  r = test::run_command("vdb_print -l " + test::shell_quote(d.file("out.vdb")));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("density"), std::string::npos) << r.out;
}

INSTANTIATE_TEST_SUITE_P(TestData, VdbRealFile,
                         ::testing::Values(DataFile{"vdb/bunny_ls_d256_zip.vdb"}, DataFile{"vdb/dragon_fog_d256.vdb"}),
                         [](const auto& p) {
                           return std::string(p.param.path).find("bunny") != std::string::npos ? "bunny_level_set"
                                                                                               : "dragon_fog";
                         });

TEST(VdbGrids, DefaultIsTheFirstFloatGridAndGridPicksByName) {
  TempDir d;
  auto vel = openvdb::Vec3SGrid::create();
  vel->setName("vel");
  vel->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 0, 0));
  write_grids(d.file("m.vdb"),
              {vel, box_grid("first", 0, 1, {0, 0, 0}, {9, 4, 3}), box_grid("second", 0, 2, {-5, 3, 7}, {20, 13, 40})});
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
  write_grids(d.file("m.vdb"),
              {box_grid("first", 0, 1, {0, 0, 0}, {3, 3, 3}), box_grid("second", 0, 2, {0, 0, 0}, {3, 3, 3})});
  auto r = test::run_sokudo({"volume", d.file("m.vdb"), "--grid", "nope", "-o", d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2);
  for (const char* s : {"m.vdb", "'nope'", "'first'", "'second'"})
    EXPECT_NE(r.err.find(s), std::string::npos) << s << " in " << r.err;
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

// An instance (a grid sharing another's tree, as openvdb writes a shallow copy) converts like the
// grid it shares; an instance whose parent is a grid of another value type, whose tree is not
// walked before libopenvdb reads it, is refused. libopenvdb reads every grid's metadata and
// transform on open, so those of the instance and of the vec3 grid are walked too.
TEST(VdbGrids, InstancedGridsConvertLikeTheirParentAndHostileParentsAreRefused) {
  TempDir d;
  auto a = box_grid("a", 0, 3, {-4, 0, 2}, {30, 9, 12});
  auto b = a->copyGrid();  // shares a's tree: written as an instance of "a"
  b->setName("b");
  auto vel = openvdb::Vec3SGrid::create();
  vel->setName("v");
  vel->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 0, 0));
  write_grids(d.file("i.vdb"), {a, vel, b});
  const auto bytes = test::read_file(d.file("i.vdb"));
  // The instance's descriptor: name "b", its type name, then its parent name "a" (u32 length 1).
  const std::string type = "Tree_float_5_4_3";
  std::string needle =
      std::string("\x01\0\0\0b", 5) + std::string("\x10\0\0\0", 4) + type + std::string("\x01\0\0\0a", 5);
  const size_t at = std::string(bytes.begin(), bytes.end()).find(needle);
  ASSERT_NE(at, std::string::npos) << "no descriptor of an instance of 'a'";
  for (const char* grid : {"a", "b"}) {
    auto r =
        test::run_sokudo({"volume", d.file("i.vdb"), "--grid", grid, "-o", d.file(std::string(grid) + ".sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << grid << ": " << r.err;
    ASSERT_EQ(
        test::run_sokudo({"extract", d.file(std::string(grid) + ".sok"), "-o", d.file(std::string(grid) + ".raw")})
            .exit_code,
        0);
  }
  EXPECT_EQ(read_values<float>(d.file("b.raw")), read_values<float>(d.file("a.raw")));
  EXPECT_EQ(read_values<float>(d.file("a.raw")), dense_by_accessor(*a, a->evalActiveVoxelBoundingBox()));
  // The parent renamed to the vec3 grid "v": refused before libopenvdb reads v's tree for it.
  auto hostile = bytes;
  hostile[at + needle.size() - 1] = 'v';
  test::write_file(d.file("h.vdb"), hostile.data(), hostile.size());
  auto r = test::run_sokudo({"volume", d.file("h.vdb"), "--grid", "a", "-o", d.file("h.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("h.vdb"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("is an instance of 'v'"), std::string::npos) << r.err;
  EXPECT_FALSE(test::file_exists(d.file("h.sok")));
}

// libopenvdb parses the header's uuid as text; a uuid it cannot parse leaves its stream failed
// and every later length uninitialised (a fuzz find: tests/fuzz/vdb/oom-uuid-not-canonical.vdb
// made it build 1.6 GB strings). Such a header is refused before libopenvdb reads it.
TEST(VdbGrids, AUuidLibopenvdbCannotParseIsRefused) {
  TempDir d;
  write_grids(d.file("g.vdb"), {box_grid("g", 0, 1, {0, 0, 0}, {5, 5, 5})});
  ASSERT_EQ(test::run_sokudo({"volume", d.file("g.vdb"), "-o", d.file("g.sok"), "-q"}).exit_code, 0);
  auto bytes = test::read_file(d.file("g.vdb"));
  const size_t uuid_at = 8 + 4 + 8 + 1;  // magic, file version, library version, has-offsets flag
  for (const auto& [at, c] : std::vector<std::pair<size_t, char>>{{0, ' '}, {8, '0'}, {35, 'g'}}) {
    auto bad = bytes;
    bad[uuid_at + at] = static_cast<unsigned char>(c);
    test::write_file(d.file("u.vdb"), bad.data(), bad.size());
    auto r = test::run_sokudo({"volume", d.file("u.vdb"), "-o", d.file("u.sok"), "-q"});
    EXPECT_EQ(r.exit_code, 2) << at;
    EXPECT_NE(r.err.find("u.vdb"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("uuid"), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(d.file("u.sok")));
  }
  const std::string found = test::test_scripts_dir() + "/../fuzz/vdb/oom-uuid-not-canonical.vdb";
  ASSERT_TRUE(test::file_exists(found)) << found;
  auto r = test::run_sokudo({"volume", found, "-o", d.file("f.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("uuid"), std::string::npos) << r.err;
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

// OpenVDB is a module loaded on first use (formats/io/vdb_module.h): a command that reads no
// .vdb file does not load libopenvdb (its ~52,000 relocations cost ~40 ms of every start); one
// that does loads it, so the check can fail.
TEST(VdbModule, LibopenvdbIsLoadedOnlyForVdbFiles) {
  TempDir d;
  write_grids(d.file("a.vdb"), {box_grid("density", 0, 1, {0, 0, 0}, {9, 4, 3})});
  auto vdb = test::run_command("LD_DEBUG=libs " + test::shell_quote(test::sokudo_bin()) + " volume " +
                               test::shell_quote(d.file("a.vdb")) + " -q -o " + test::shell_quote(d.file("a.sok")));
  ASSERT_EQ(vdb.exit_code, 0) << vdb.err;
  EXPECT_NE(vdb.err.find("calling init: /lib/x86_64-linux-gnu/libopenvdb"), std::string::npos) << vdb.err;
  auto info = test::run_command("LD_DEBUG=libs " + test::shell_quote(test::sokudo_bin()) + " info " +
                                test::shell_quote(d.file("a.sok")));
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_NE(info.err.find("calling init:"), std::string::npos) << info.err;  // LD_DEBUG did report
  EXPECT_EQ(info.err.find("libopenvdb"), std::string::npos) << info.err;
  EXPECT_EQ(info.err.find("libsokudo_vdb"), std::string::npos) << info.err;
}

// Without the module, .vdb input and output are refused with the file, the cause and the
// places looked at; nothing is written.
TEST(VdbModule, AMissingModuleIsAClearErrorAndNothingIsWritten) {
  TempDir d;
  write_grids(d.file("a.vdb"), {box_grid("density", 0, 1, {0, 0, 0}, {9, 4, 3})});
  ASSERT_EQ(test::run_sokudo({"volume", d.file("a.vdb"), "-o", d.file("a.sok"), "-q"}).exit_code, 0);
  const std::string env = "SOKUDO_VDB_MODULE=" + test::shell_quote(d.file("gone/libsokudo_vdb.so")) + " ";
  const std::string bin = test::shell_quote(test::sokudo_bin());
  auto in = test::run_command(env + bin + " volume " + test::shell_quote(d.file("a.vdb")) + " -q -o " +
                              test::shell_quote(d.file("b.sok")));
  EXPECT_EQ(in.exit_code, 2) << in.err;
  auto out = test::run_command(env + bin + " extract " + test::shell_quote(d.file("a.sok")) + " -o " +
                               test::shell_quote(d.file("b.vdb")));
  EXPECT_NE(out.exit_code, 0) << out.err;
  EXPECT_LT(out.exit_code, 128) << out.err;
  for (const auto* r : {&in, &out}) {
    EXPECT_NE(r->err.find("OpenVDB support"), std::string::npos) << r->err;
    EXPECT_NE(r->err.find("gone/libsokudo_vdb.so"), std::string::npos) << r->err;
    EXPECT_NE(r->err.find("SOKUDO_VDB_MODULE"), std::string::npos) << r->err;
  }
  EXPECT_NE(in.err.find("a.vdb"), std::string::npos) << in.err;
  EXPECT_NE(out.err.find("b.vdb"), std::string::npos) << out.err;
  std::vector<std::string> left = test::list_dir(d.path());
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<std::string>{"a.sok", "a.vdb"}));
}

// Lengths and offsets that run past the end, and files cut inside the header, metadata or grid
// descriptors, are refused before libopenvdb reads them (it would allocate by them, or use a
// length it failed to read); the valid file itself still converts.
TEST(VdbGrids, HostileLengthsOffsetsAndTruncationAreRefusedBeforeOpenVdbReadsThem) {
  TempDir d;
  write_grids(d.file("ok.vdb"),
              {box_grid("first", 0, 1, {0, 0, 0}, {5, 4, 3}), box_grid("second", 0, 2, {0, 0, 0}, {3, 3, 3})});
  ASSERT_EQ(test::run_sokudo({"volume", d.file("ok.vdb"), "-o", d.file("ok.sok"), "-q"}).exit_code, 0);
  const auto good = test::read_file(d.file("ok.vdb"));
  // The first grid's name length sits after the header (8 + 4 + 8 + 1 + 36 bytes), the file's
  // metadata count (4) and the grid count (4), when the file has no metadata.
  uint32_t meta_count;
  std::memcpy(&meta_count, &good[57], 4);
  ASSERT_EQ(meta_count, 0u);
  ASSERT_EQ(good[8], 224);  // the version
  ASSERT_EQ(good[20], 1);   // has grid offsets
  const size_t name_len_at = 57 + 4 + 4;
  const auto refused = [&](const std::vector<unsigned char>& bytes, const std::string& needle,
                           const std::string& what) {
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
  // Versions libopenvdb only warns about (it reads on, trusting the lengths), and files without
  // grid offsets, are not walked and so not read.
  b = good;
  b[8] = 225;
  refused(b, "OpenVDB file version 225 is not read", "version 225");
  b = good;
  b[20] = 0;
  refused(b, "without grid offsets", "no grid offsets");
  // Metadata libopenvdb reads by its own rules: a fixed-size type stated at another length (it
  // reads its own size and the rest of the file shifts), and the delayed-load metadata's leaf
  // count (it sizes vectors by it).
  const auto find = [&](const std::string& s) {
    return size_t(std::search(good.begin(), good.end(), s.begin(), s.end()) - good.begin());
  };
  const size_t vec3i = find("vec3i"), delayed = find("__delayedload");
  ASSERT_LT(vec3i, good.size());
  ASSERT_LT(delayed, good.size());
  b = good;
  b[vec3i + 3] = '2';  // vec2i, 8 bytes, stated as 12
  refused(b, "is a vec2i (8 bytes) stated as 12 bytes", "metadata size");
  b = good;
  const uint32_t leaves = 0x7fffffffu;
  std::memcpy(&b[delayed + 13 + 4], &leaves, 4);
  refused(b, "2147483647 leaves cannot fit", "delayed-load leaf count");
  // Truncation anywhere up to the first grid's transform.
  for (size_t cut : {size_t(10), size_t(40), name_len_at + 2, offsets_at + 3, offsets_at + 30, offsets_at + 60}) {
    std::vector<unsigned char> t(good.begin(), good.begin() + std::min(cut, good.size()));
    refused(t, "not a valid OpenVDB file", "cut at " + std::to_string(cut));
  }
}

namespace {

// Where the tree of a file's first grid sits, for a grid written with a UniformScaleMap
// transform and one root child: the layout formats/io/vdb_file_check.cpp walks, found here from
// the transform's type name (the map is five Vec3d).
struct TreeLayout {
  size_t root_counts = 0;    // tile count u32, child count u32 (after buffer count and background)
  size_t l2_child_mask = 0;  // the 32^3 node's child mask (after the child's origin)
  size_t l2_values = 0;      // its tile values (after both 4096-byte masks)
  size_t l1_child_mask = 0;  // the first 16^3 node's child mask, when the 32^3 node's values are raw
};

TreeLayout locate_tree(const std::vector<unsigned char>& b) {
  const std::string map = "UniformScaleMap";
  const auto it = std::search(b.begin(), b.end(), map.begin(), map.end());
  TreeLayout t;
  if (it == b.end()) return t;
  t.root_counts = size_t(it - b.begin()) + map.size() + 5 * 24 + 4 + 4;
  t.l2_child_mask = t.root_counts + 8 + 12;
  t.l2_values = t.l2_child_mask + 2 * 4096;
  t.l1_child_mask = t.l2_values + 1 + 32768 * 4;  // metadata byte 6, raw values
  return t;
}

uint32_t u32_at(const std::vector<unsigned char>& b, size_t at) {
  uint32_t v;
  std::memcpy(&v, &b[at], 4);
  return v;
}

size_t bits_set(const std::vector<unsigned char>& b, size_t at, size_t bytes) {
  size_t n = 0;
  for (size_t i = 0; i < bytes; ++i) n += size_t(__builtin_popcount(b[at + i]));
  return n;
}

void write_grids_compressed(const std::string& path, const openvdb::GridPtrVec& grids, uint32_t compression) {
  openvdb::io::File f(path);
  f.setCompression(compression);
  f.write(grids);
  f.close();
}

}  // namespace

// A file whose tree claims more nodes than its bytes hold (the fuzz finding: one changed byte of
// a child count made libopenvdb build ~10,700 nodes, 2.9 GB, from a 614-byte file) is refused
// before libopenvdb reads the tree; so are masks, compression bytes, size prefixes, origins and
// map types that the walk of the file cannot follow. Each case is one mutation of a file
// openvdb wrote, and the unmutated file converts.
TEST(VdbGrids, TreeNodesTheFileCannotBackAreRefusedBeforeOpenVdbAllocatesThem) {
  TempDir d;
  auto grid = box_grid("box", 0, 1, {3, 5, 7}, {40, 20, 25});
  write_grids_compressed(d.file("raw.vdb"), {grid}, openvdb::io::COMPRESS_NONE);
  write_grids_compressed(d.file("zip.vdb"), {grid}, openvdb::io::COMPRESS_ZIP);
  for (const char* f : {"raw.vdb", "zip.vdb"}) {
    auto r = test::run_sokudo({"volume", d.file(f), "-o", d.file("ok.sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << f << ": " << r.err;
  }
  const auto raw = test::read_file(d.file("raw.vdb"));
  const auto zip = test::read_file(d.file("zip.vdb"));
  const TreeLayout t = locate_tree(raw), tz = locate_tree(zip);
  ASSERT_NE(t.root_counts, 0u);
  ASSERT_NE(tz.root_counts, 0u);
  // The positions are right: no tiles, one root child, one 16^3 node below it, and the leaves
  // openvdb counts below that.
  ASSERT_EQ(u32_at(raw, t.root_counts), 0u);
  ASSERT_EQ(u32_at(raw, t.root_counts + 4), 1u);
  ASSERT_EQ(bits_set(raw, t.l2_child_mask, 4096), 1u);
  ASSERT_EQ(raw[t.l2_values], 6);  // no active-mask compression: all values follow
  ASSERT_EQ(bits_set(raw, t.l1_child_mask, 512), size_t(grid->tree().leafCount()));

  const auto refused = [&](std::vector<unsigned char> bytes, const std::string& needle, const std::string& what) {
    test::write_file(d.file("bad.vdb"), bytes.data(), bytes.size());
    auto r = test::run_sokudo({"volume", d.file("bad.vdb"), "-o", d.file("bad.sok"), "-q"});
    EXPECT_EQ(r.exit_code, 2) << what << ": " << r.err;
    for (const std::string& s : {std::string("bad.vdb"), std::string("grid 0 'box'"), needle}) {
      EXPECT_NE(r.err.find(s), std::string::npos) << what << ": '" << s << "' not in " << r.err;
    }
    EXPECT_FALSE(test::file_exists(d.file("bad.sok"))) << what;
  };
  const auto with_u32 = [](std::vector<unsigned char> b, size_t at, uint32_t v) {
    std::memcpy(&b[at], &v, 4);
    return b;
  };
  refused(with_u32(raw, t.root_counts + 4, 0x8d000000u), "claims 0 tiles and 2365587456 child nodes",
          "root child count");
  // Two children: the count fits the bytes, the second child's origin does not.
  refused(with_u32(raw, t.root_counts + 4, 2), "root child origin of 12 bytes", "one root child more");
  refused(with_u32(raw, t.root_counts, 1u << 30), "claims 1073741824 tiles", "root tile count");
  auto b = raw;
  std::fill(b.begin() + long(t.l2_child_mask), b.begin() + long(t.l2_child_mask + 4096), 0xff);
  refused(b, "has 32768 child bits set", "32^3 child mask all set");
  b = raw;
  std::fill(b.begin() + long(t.l1_child_mask), b.begin() + long(t.l1_child_mask + 512), 0xff);
  refused(b, "has 4096 child bits set", "16^3 child mask all set");
  b = raw;  // one leaf more than the topology holds
  size_t clear = t.l1_child_mask;
  while (b[clear] == 0xff) ++clear;
  b[clear] = uint8_t(b[clear] | (b[clear] + 1));
  refused(b, "topology", "one child bit more");
  b = raw;
  b[t.l2_values] = 9;
  refused(b, "compression byte 9", "metadata byte past the defined values");
  b = raw;
  b[t.l2_values] = 2;  // an inactive value follows only with active-mask compression
  refused(b, "compression byte 2 (6 without active-mask compression)", "metadata byte without mask compression");
  // The zip file's 32^3 node values: metadata byte, then the i64 size prefix.
  ASSERT_EQ(zip[tz.l2_values], 6);
  int64_t size = int64_t(1) << 40;
  b = zip;
  std::memcpy(&b[tz.l2_values + 1], &size, 8);
  refused(b, "states 1099511627776 compressed bytes for 131072 bytes of values", "zip size past the node");
  b = zip;  // a zip payload that does not inflate (libopenvdb would throw and leak the node)
  std::fill(b.begin() + long(tz.l2_values + 9), b.begin() + long(tz.l2_values + 13), 0xff);
  refused(b, "zip data does not decompress to the node's values", "corrupt zip payload");
  size = -12345;
  std::memcpy(&b[tz.l2_values + 1], &size, 8);
  refused(b, "states 12345 uncompressed bytes; the node stores 131072", "raw size not the node's");
  b = raw;
  b[t.root_counts - 8 - 5 * 24 - 1] = 'X';  // the last letter of the map type name
  refused(b, "unknown transform map type 'UniformScaleMaX'", "map type");
}

// Root tiles: out of order or repeated origins (a repeated child origin would leak the node it
// replaces), origins off the 4096-voxel grid and active flags other than 0 and 1 are refused.
TEST(VdbGrids, RootTilesOutOfOrderOffTheGridOrWithABadFlagAreRefused) {
  TempDir d;
  auto g = openvdb::FloatGrid::create(0.f);
  g->setName("tiles");
  g->tree().addTile(3, openvdb::Coord(0, 0, 0), 1.f, true);
  g->tree().addTile(3, openvdb::Coord(4096, 0, 0), 2.f, false);
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  write_grids(d.file("t.vdb"), {g});
  const auto good = test::read_file(d.file("t.vdb"));
  const TreeLayout t = locate_tree(good);
  ASSERT_NE(t.root_counts, 0u);
  ASSERT_EQ(u32_at(good, t.root_counts), 2u);
  ASSERT_EQ(u32_at(good, t.root_counts + 4), 0u);
  const size_t tile0 = t.root_counts + 8, tile1 = tile0 + 17;  // origin i32 x3, float, active u8
  ASSERT_EQ(u32_at(good, tile1), 4096u);
  const auto refused = [&](const std::vector<unsigned char>& bytes, const std::string& needle) {
    test::write_file(d.file("bad.vdb"), bytes.data(), bytes.size());
    auto r = test::run_sokudo({"volume", d.file("bad.vdb"), "-o", d.file("bad.sok"), "-q"});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("bad.vdb"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << needle << " not in " << r.err;
    EXPECT_FALSE(test::file_exists(d.file("bad.sok")));
  };
  auto b = good;
  std::memset(&b[tile1], 0, 4);
  refused(b, "root tile origins at byte " + std::to_string(tile1) + " are repeated or out of order");
  b = good;
  b[tile1] = 5;
  refused(b, "root tile origin 4101,0,0 at byte " + std::to_string(tile1) + " is not a multiple of 4096");
  b = good;
  const int32_t far_out = 1 << 30;  // copyToDense's box splitting would overflow int
  std::memcpy(&b[tile1 + 4], &far_out, 4);
  refused(b, "root tile origin 4096,1073741824,0 at byte " + std::to_string(tile1) + " lies beyond +-2^29 voxels");
  b = good;
  b[tile0 + 16] = 2;
  refused(b, "root tile at byte " + std::to_string(tile0) + " has active flag 2");
}

// Every compression the writer offers, half floats, doubles, several root children at
// negative origins, and every .vdb in tests/data pass the walk and convert exactly.
TEST(VdbGrids, ValidFilesOfEveryFlavourPassTheChecksAndConvertExactly) {
  TempDir d;
  std::vector<std::string> files;
  auto box = box_grid("box", 0, 1, {-20, -3, -5}, {30, 9, 12});   // eight root children
  box->tree().addTile(1, openvdb::Coord(64, 64, 64), 3.f, true);  // an active 8^3 tile
  using namespace openvdb::io;
  const std::pair<const char*, uint32_t> flavours[] = {
      {"none", COMPRESS_NONE},          {"zip", COMPRESS_ZIP},
      {"active", COMPRESS_ACTIVE_MASK}, {"zip_active", COMPRESS_ZIP | COMPRESS_ACTIVE_MASK},
      {"blosc", COMPRESS_BLOSC},        {"blosc_active", COMPRESS_BLOSC | COMPRESS_ACTIVE_MASK}};
  for (bool as_half : {false, true}) {
    box->setSaveFloatAsHalf(as_half);
    for (const auto& [name, compression] : flavours) {
      files.push_back(d.file(std::string(as_half ? "half_" : "") + name + ".vdb"));
      write_grids_compressed(files.back(), {box}, compression);
    }
  }
  auto dbl = openvdb::DoubleGrid::create(-1.0);
  dbl->setName("d");
  auto acc = dbl->getAccessor();
  for (int z = -9; z < 9; ++z)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 20; ++x) acc.setValue(openvdb::Coord(x, y, z), 1.0 / double(30 + x + 3 * y + 7 * z));
  files.push_back(d.file("double.vdb"));
  write_grids(files.back(), {dbl});
  const std::string shared = test::test_data("vdb");
  ASSERT_FALSE(shared.empty()) << "tests/data/vdb is missing";
  const size_t generated = files.size();
  for (const std::string& n : test::list_dir(shared)) {
    if (n.size() > 4 && n.compare(n.size() - 4, 4, ".vdb") == 0) files.push_back(shared + "/" + n);
  }
  ASSERT_GE(files.size(), generated + 2) << "the real .vdb files of tests/data/vdb are missing";
  for (const std::string& f : files) {
    SCOPED_TRACE(f);
    auto r = test::run_sokudo({"volume", f, "-o", d.file("a.sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("a.raw")}).exit_code, 0);
    openvdb::io::File in(f);
    in.open();
    openvdb::GridBase::Ptr g = in.getGrids()->front();
    in.close();
    if (auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g)) {
      EXPECT_EQ(read_values<float>(d.file("a.raw")), dense_by_accessor(*fg, fg->evalActiveVoxelBoundingBox()));
    } else {
      auto dg = openvdb::gridPtrCast<openvdb::DoubleGrid>(g);
      ASSERT_TRUE(dg);
      EXPECT_EQ(read_values<double>(d.file("a.raw")), dense_by_accessor(*dg, dg->evalActiveVoxelBoundingBox()));
    }
    std::remove(d.file("a.sok").c_str());
    std::remove(d.file("a.raw").c_str());
  }
}
