// Voxel geometry from every reader, through the built CLI: h5py and tifffile write the inputs
// (tests/scripts/geometry_reference.py), `info --json` reports what the archive holds, nibabel
// judges the NIfTI that `extract` writes.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "formats/archive/exit_codes.h"
#include "tests/support/test_support.h"

using sokudo::test::TempDir;
namespace test = sokudo::test;

namespace {

struct Geometry {
  std::array<double, 3> spacing{}, origin{};
  std::string units;
};

// Converts `args` into DIR/NAME.sok and reads back the archive's geometry.
Geometry convert_and_read(const TempDir& d, const std::string& name, std::vector<std::string> args,
                          std::string* err = nullptr) {
  args.insert(args.begin(), "volume");
  args.insert(args.end(), {"-o", d.file(name + ".sok")});
  auto r = test::run_sokudo(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (err) *err = r.err;
  r = test::run_sokudo({"info", d.file(name + ".sok"), "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  Geometry g;
  if (r.exit_code != 0) return g;
  const auto o = nlohmann::json::parse(r.out)["objects"][0];
  for (int a = 0; a < 3; ++a) g.spacing[a] = o["spacing"][a], g.origin[a] = o["origin"][a];
  g.units = o["units"];
  return g;
}

void expect_same(const Geometry& a, const Geometry& b, const std::string& what) {
  for (int i = 0; i < 3; ++i) {
    // TIFF resolutions are rationals that libtiff hands out as float: 1e-6 relative.
    EXPECT_NEAR(a.spacing[i], b.spacing[i], 1e-6 * b.spacing[i]) << what << " spacing axis " << i;
    EXPECT_NEAR(a.origin[i], b.origin[i], 1e-9) << what << " origin axis " << i;
  }
  EXPECT_EQ(a.units, b.units) << what;
}

class GeometryInputs : public ::testing::Test {
 protected:
  void SetUp() override {
    auto r = test::run_python("geometry_reference.py", {"write", dir_.path()});
    ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  }
  std::string in(const char* name) const { return dir_.file(name); }
  const std::vector<std::string> raw_args_{"--dims", "40,30,20", "--dtype", "u16"};
  TempDir dir_;
};

TEST_F(GeometryInputs, RawHdf5AndImageJTiffGiveTheSameGeometry) {
  std::vector<std::string> raw = {in("ct.raw"), "--spacing", "957,957,1500", "--units", "um"};
  raw.insert(raw.end(), raw_args_.begin(), raw_args_.end());
  const Geometry want = convert_and_read(dir_, "raw", raw);
  EXPECT_EQ(want.spacing, (std::array<double, 3>{957, 957, 1500}));
  EXPECT_EQ(want.units, "um");
  expect_same(convert_and_read(dir_, "h5", {in("ct_element.h5")}), want, "HDF5 element_size_um");
  expect_same(convert_and_read(dir_, "tif", {in("ct_imagej.tif")}), want, "ImageJ TIFF");
  // extract writes the geometry back as nibabel reads it: zooms, unit and the voxel-centre affine.
  for (const char* name : {"raw", "h5", "tif"}) {
    const std::string nii = dir_.file(std::string(name) + ".nii");
    auto r = test::run_sokudo({"extract", dir_.file(std::string(name) + ".sok"), "-o", nii});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = test::run_python("geometry_reference.py", {"nifti", nii, "957,957,1500", "0,0,0", "micron"});
    EXPECT_EQ(r.exit_code, 0) << name << ": " << r.out << r.err;
  }
}

TEST_F(GeometryInputs, DxchangeResolutionIsTheVoxelSizeInItsUnit) {
  const Geometry g = convert_and_read(dir_, "dx", {in("ct_dxchange.h5")});
  EXPECT_EQ(g.spacing, (std::array<double, 3>{0.957, 0.957, 0.957}));
  EXPECT_EQ(g.units, "mm");  // the value's units attribute (a UTF-8 string), not the micrometre default
}

TEST_F(GeometryInputs, NexusNxdataAxesGiveSpacingOriginAndFlips) {
  auto r = test::run_sokudo({"volume", in("ct_nxdata.h5"), "-o", dir_.file("nx.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"info", dir_.file("nx.sok"), "--json"});
  const auto o = nlohmann::json::parse(r.out)["objects"][0];
  const double spacing[3] = {0.25, 0.5, 2}, origin[3] = {4.875, -3, 101};  // centres, edges, descending centres
  for (int a = 0; a < 3; ++a) {
    EXPECT_DOUBLE_EQ(o["spacing"][a].get<double>(), spacing[a]) << a;
    EXPECT_DOUBLE_EQ(o["origin"][a].get<double>(), origin[a]) << a;
  }
  EXPECT_EQ(o["units"], "um");
  ASSERT_TRUE(o.contains("axes")) << r.out;  // z runs down: a flip
  EXPECT_DOUBLE_EQ(o["axes"][2][2].get<double>(), -2.0);
  EXPECT_DOUBLE_EQ(o["axes"][0][0].get<double>(), 0.25);
}

TEST_F(GeometryInputs, Minc2StepAndStartGiveSpacingAndTheCornerOrigin) {
  const Geometry g = convert_and_read(dir_, "minc", {in("ct_minc.h5")});
  const std::array<double, 3> step{0.957, 0.957, 1.5}, start{10, -20, 30};
  for (int a = 0; a < 3; ++a) {
    EXPECT_DOUBLE_EQ(g.spacing[a], step[a]);
    EXPECT_DOUBLE_EQ(g.origin[a], start[a] - 0.5 * step[a]);  // MINC's start is voxel 0's centre
  }
  EXPECT_EQ(g.units, "mm");
  const std::string nii = dir_.file("minc.nii");
  ASSERT_EQ(test::run_sokudo({"extract", dir_.file("minc.sok"), "-o", nii}).exit_code, 0);
  auto r = test::run_python("geometry_reference.py", {"nifti", nii, "0.957,0.957,1.5", "9.5215,-20.4785,29.25", "mm"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

TEST_F(GeometryInputs, Minc2DirectionCosinesAndANegativeStepAreKeptAsTheWorldMap) {
  auto r = test::run_sokudo({"volume", in("ct_minc_rot.h5"), "-o", dir_.file("mr.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"info", dir_.file("mr.sok"), "--json"});
  const auto o = nlohmann::json::parse(r.out)["objects"][0];
  ASSERT_TRUE(o.contains("axes")) << r.out;
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  const double want[3][3] = {{0.957 * c, 0.957 * s, 0}, {-0.957 * s, 0.957 * c, 0}, {0, 0, -1.5}};
  const double start[3] = {10, -20, 30}, step[3] = {0.957, 0.957, -1.5};
  const double dir[3][3] = {{c, s, 0}, {-s, c, 0}, {0, 0, 1}};
  for (int k = 0; k < 3; ++k) {
    double corner = 0;  // voxel 0's corner: sum over the axes of (start - step / 2) * direction
    for (int a = 0; a < 3; ++a) corner += (start[a] - 0.5 * step[a]) * dir[a][k];
    EXPECT_NEAR(o["origin"][k].get<double>(), corner, 1e-9) << k;
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(o["axes"][a][k].get<double>(), want[a][k], 1e-9) << a << " " << k;
  }
  EXPECT_NEAR(o["spacing"][2].get<double>(), 1.5, 1e-12);
}

TEST_F(GeometryInputs, PlainTiffResolutionInCentimetresIsStoredInMillimetres) {
  const Geometry g = convert_and_read(dir_, "cm", {in("ct_cm.tif")});
  for (double s : g.spacing) EXPECT_NEAR(s, 0.957, 1e-6);
  EXPECT_EQ(g.units, "mm");
}

TEST_F(GeometryInputs, TheCommandLineWinsAndTheSummarySaysWhatTheFileHad) {
  auto r = test::run_sokudo({"volume", in("ct_element.h5"), "--spacing", "1,2,3", "--origin", "-1,0.5,7", "--units",
                             "mm", "-o", dir_.file("o.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("spacing 1 x 2 x 3 mm, origin -1, 0.5, 7"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("instead of /exchange/data attribute element_size_um: spacing 957 x 957 x 1500 um"),
            std::string::npos)
      << r.out;
  const Geometry g = convert_and_read(dir_, "o2", {in("ct_element.h5"), "--spacing", "1,2,3", "--units", "mm"});
  EXPECT_EQ(g.spacing, (std::array<double, 3>{1, 2, 3}));
  EXPECT_EQ(g.units, "mm");
}

TEST_F(GeometryInputs, AFilesOwnBadSpacingBecomesOneWithAWarningNamingFileAndField) {
  std::string err;
  Geometry g = convert_and_read(dir_, "bad1", {in("bad_imagej.tif")}, &err);
  EXPECT_EQ(g.spacing[2], 1.0);
  EXPECT_NE(err.find(in("bad_imagej.tif") + ": ImageJ"), std::string::npos) << err;
  EXPECT_NE(err.find("the spacing along z is 0; using 1"), std::string::npos) << err;
  g = convert_and_read(dir_, "bad2", {in("bad_element.h5")}, &err);
  EXPECT_EQ(g.spacing, (std::array<double, 3>{1, 1, 1}));  // z was NaN; x and y were 1
  EXPECT_NE(err.find("element_size_um: the spacing along z is nan"), std::string::npos) << err;
  g = convert_and_read(dir_, "bad3", {in("bad_minc.h5")}, &err);
  EXPECT_EQ(g.spacing, (std::array<double, 3>{1, 1, 2}));  // x NaN -> 1; z's negative step is its length
  EXPECT_NE(err.find(in("bad_minc.h5") + ": MINC2"), std::string::npos) << err;
  EXPECT_NE(err.find("the voxel-to-world map is singular or not finite"), std::string::npos) << err;
  auto info = test::run_sokudo({"info", dir_.file("bad3.sok"), "--json"});
  EXPECT_FALSE(nlohmann::json::parse(info.out)["objects"][0].contains("axes")) << info.out;
}

TEST_F(GeometryInputs, ABadOverrideIsRefusedNamingTheFlagAndNothingIsPublished) {
  const std::vector<std::vector<std::string>> bad = {
      {"--spacing", "1,0,1"},   {"--spacing", "1,-2,1"}, {"--spacing", "1,nan,1"},
      {"--spacing", "inf,1,1"}, {"--spacing", "1,2"},    {"--spacing", "1,2,3,4"},
      {"--origin", "0,inf,0"},  {"--origin", "a,b,c"},   {"--units", "furlongs"},
  };
  for (const auto& flags : bad) {
    std::vector<std::string> args = {"volume", in("ct.raw"), "-o", dir_.file("x.sok")};
    args.insert(args.end(), raw_args_.begin(), raw_args_.end());
    args.insert(args.end(), flags.begin(), flags.end());
    auto r = test::run_sokudo(args);
    EXPECT_EQ(r.exit_code, sokudo::kExitUsage) << flags[0] << " " << flags[1] << ": " << r.err;
    EXPECT_NE(r.err.find(flags[0]), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(dir_.file("x.sok"))) << flags[1];
  }
}

TEST_F(GeometryInputs, ARotatedSformIsKeptWholeAndWrittenBackByExtract) {
  auto r = test::run_python("geometry_reference.py", {"rotated", in("rot.nii")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto want = nlohmann::json::parse(r.out);  // the 3x3 part, column by column
  r = test::run_sokudo({"volume", in("rot.nii"), "-o", in("rot.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"info", in("rot.sok"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto o = nlohmann::json::parse(r.out)["objects"][0];
  ASSERT_TRUE(o.contains("axes")) << r.out;
  const double spacing[3] = {1, 1.5, 2};
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(o["axes"][c][k].get<double>(), want[c][k].get<double>(), 1e-7);
    EXPECT_NEAR(o["spacing"][c].get<double>(), spacing[c], 1e-6);  // the columns' lengths
  }
  // Back out through NIfTI (the affine nibabel reads is the input's) and through OpenVDB and in again.
  ASSERT_EQ(test::run_sokudo({"extract", in("rot.sok"), "-o", in("back.nii")}).exit_code, 0);
  r = test::run_python("geometry_reference.py", {"same-affine", in("rot.nii"), in("back.nii")});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  ASSERT_EQ(test::run_sokudo({"extract", in("rot.sok"), "-o", in("back.vdb")}).exit_code, 0);
  r = test::run_sokudo({"volume", in("back.vdb"), "-o", in("vdb.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"info", in("vdb.sok"), "--json"});
  const auto v = nlohmann::json::parse(r.out)["objects"][0];
  ASSERT_TRUE(v.contains("axes")) << r.out;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(v["axes"][c][k].get<double>(), want[c][k].get<double>(), 1e-7);
}

TEST_F(GeometryInputs, ASingularSformIsNotUsedAndTheWarningSaysSo) {
  ASSERT_EQ(test::run_python("geometry_reference.py", {"singular", in("sing.nii")}).exit_code, 0);
  auto r = test::run_sokudo({"volume", in("sing.nii"), "-o", in("sing.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find(in("sing.nii") + ": the sform is singular"), std::string::npos) << r.err;
  r = test::run_sokudo({"info", in("sing.sok"), "--json"});
  EXPECT_FALSE(nlohmann::json::parse(r.out)["objects"][0].contains("axes")) << r.out;
}

}  // namespace
