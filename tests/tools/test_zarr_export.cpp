// sokudo export (OME-Zarr) through the built binary, checked by readers that are not ours:
// python3-zarr reads the Zarr v2 exports, zarrita (npm, under node) the sharded Zarr v3 ones,
// and tests/scripts/zarr_reference.py compares every level of every real test volume, voxel for
// voxel, with `sokudo extract` (and checks the multiscales and each shard's CRC-32C itself).
#include <gtest/gtest.h>

#include <cctype>
#include <string>
#include <vector>

#include "formats/archive/archive_format.h"
#include "tests/support/archive_surgery.h"
#include "tests/support/test_support.h"

namespace test = sokudo::test;
using test::TempDir;

namespace {

struct Case {
  const char* name;
  const char* file;  // under tests/data
  std::vector<std::string> flags;
};

// Every real volume of tests/data, and the store kinds an export must handle: native integer
// and float, 4D, quantized (u8, u16 with a window) with empty bricks, f16 (widened to f32).
const std::vector<Case>& cases() {
  static const std::vector<Case> c = {
      {"ch2_u16_window_empty",
       "volumes/ch2better.nii.gz",
       {"--store", "u16", "--window", "0:200", "--empty-below", "5"}},
      {"itk_t1", "volumes/itk_KmeansTest_T1.nii.gz", {}},
      {"bigendian_u8", "volumes/nibabel_anatomical_bigendian.nii", {"--store", "u8"}},
      {"example4d", "volumes4d/example4d.nii.gz", {}},
      {"functional_sclslope", "volumes4d/nibabel_functional_sclslope.nii", {}},
      {"minc2_f16", "hdf5/small.mnc", {"--store", "f16"}},
      {"minc2_4d", "hdf5/minc2_4d.mnc", {}},
      {"dragon_fog", "vdb/dragon_fog_d256.vdb", {}},
      {"bunny_ls", "vdb/bunny_ls_d256_zip.vdb", {}},
  };
  return c;
}

// The number just before " <what>" in a summary ("10525 copied"); ~0 when there is none.
// (No std::regex: GCC 12's <regex> trips -Wmaybe-uninitialized in the -O1 sanitizer build.)
uint64_t summary_count(const std::string& out, const std::string& what) {
  for (size_t at = out.find(" " + what); at != std::string::npos; at = out.find(" " + what, at + 1)) {
    size_t begin = at;
    while (begin > 0 && std::isdigit(static_cast<unsigned char>(out[begin - 1]))) --begin;
    if (begin < at) return std::stoull(out.substr(begin, at - begin));
  }
  return ~uint64_t(0);
}

// The number just after "<what> " ("present 483").
uint64_t number_after(const std::string& out, const std::string& what) {
  const size_t at = out.find(what + " ");
  if (at == std::string::npos) return ~uint64_t(0);
  size_t end = at + what.size() + 1;
  while (end < out.size() && std::isdigit(static_cast<unsigned char>(out[end]))) ++end;
  return end > at + what.size() + 1 ? std::stoull(out.substr(at + what.size() + 1, end - at - what.size() - 1))
                                    : ~uint64_t(0);
}

void convert(const Case& c, const std::string& sok) {
  const std::string in = test::test_data(c.file);
  ASSERT_FALSE(in.empty()) << "tests/data/" << c.file << " is missing";
  std::vector<std::string> args = {"volume", in, "-o", sok, "-q"};
  args.insert(args.end(), c.flags.begin(), c.flags.end());
  auto r = test::run_sokudo(args);
  ASSERT_EQ(r.exit_code, 0) << c.name << ": " << r.err;
}

// Exports every case in `zarr` format and has the independent reader compare each level.
void export_and_compare_all(const std::string& zarr) {
  for (const auto& c : cases()) {
    SCOPED_TRACE(c.name);
    TempDir d;
    const std::string sok = d.file("a.sok"), out = d.file("a.ome.zarr");
    convert(c, sok);
    auto e = test::run_sokudo({"export", sok, "-o", out, "--zarr", zarr});
    ASSERT_EQ(e.exit_code, 0) << e.err;
    auto r = test::run_python("zarr_reference.py", {"check", test::sokudo_bin(), sok, out, d.path()});
    ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
    const uint64_t present = number_after(r.out, "present");
    ASSERT_NE(present, ~uint64_t(0)) << r.out;
    EXPECT_EQ(present, summary_count(e.out, "copied") + summary_count(e.out, "encoded")) << e.out;
    EXPECT_GT(present, 0u);
  }
}

TEST(ZarrExport, V2OfEveryRealVolumeEqualsExtractInPythonZarr) { export_and_compare_all("2"); }

TEST(ZarrExport, V3ShardedOfEveryRealVolumeEqualsExtractInZarrita) { export_and_compare_all("3"); }

// Payloads are copied, not re-encoded, where the codec allows; what is not copied is said.
TEST(ZarrExport, SummarySaysWhatWasCopiedEncodedAndLeftOut) {
  TempDir d;
  convert(cases()[0], d.file("q.sok"));  // u16 window, empty bricks
  auto q = test::run_sokudo({"export", d.file("q.sok"), "-o", d.file("q.ome.zarr")});
  ASSERT_EQ(q.exit_code, 0) << q.err;
  EXPECT_GT(summary_count(q.out, "copied"), 0u) << q.out;
  EXPECT_GT(summary_count(q.out, "missing"), 0u) << q.out;
  EXPECT_NE(q.out.find("physical = stored *"), std::string::npos) << q.out;
  EXPECT_NE(q.out.find("culled as empty"), std::string::npos) << q.out;
  convert(cases()[5], d.file("h.sok"));  // f16
  auto h = test::run_sokudo({"export", d.file("h.sok"), "-o", d.file("h.ome.zarr")});
  ASSERT_EQ(h.exit_code, 0) << h.err;
  EXPECT_EQ(summary_count(h.out, "copied"), 0u) << h.out;
  EXPECT_GT(summary_count(h.out, "encoded"), 0u) << h.out;
  EXPECT_NE(h.out.find("float32"), std::string::npos) << h.out;
}

TEST(ZarrExport, DamagedPayloadIsRefusedAndNothingPublished) {
  TempDir d;
  convert(cases()[1], d.file("a.sok"));
  auto a = test::load_archive(d.file("a.sok"));
  const uint32_t dir = a.sections_of_type(uint32_t(sokudo::sok::SectionType::kBrickDirectory)).at(0);
  const auto e = a.brick(dir, 0);
  ASSERT_EQ(e.state, uint8_t(sokudo::sok::BrickState::kStored));
  a.bytes[e.offset + e.stored_size / 2] ^= 0x40;  // payload checksums are not rehashed
  test::save_archive(d.file("a.sok"), a);
  for (const char* zarr : {"2", "3"}) {
    auto r = test::run_sokudo({"export", d.file("a.sok"), "-o", d.file("a.ome.zarr"), "--zarr", zarr});
    EXPECT_EQ(r.exit_code, 3) << r.err;
    EXPECT_NE(r.err.find("checksum"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("a.sok"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("level 0 brick 0:"), std::string::npos) << r.err;  // the damaged brick, named
    for (const auto& n : test::list_dir(d.path())) EXPECT_TRUE(n == "a.sok") << "left " << n;
  }
}

TEST(ZarrExport, ExistingOutputNeedsForce) {
  TempDir d;
  convert(cases()[1], d.file("a.sok"));
  const std::string out = d.file("a.ome.zarr");
  ASSERT_EQ(test::run_sokudo({"export", d.file("a.sok"), "-o", out, "--zarr", "2"}).exit_code, 0);
  auto again = test::run_sokudo({"export", d.file("a.sok"), "-o", out});
  EXPECT_EQ(again.exit_code, 4) << again.err;
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
  EXPECT_TRUE(test::file_exists(out + "/.zgroup"));  // the old export is untouched
  auto forced = test::run_sokudo({"export", d.file("a.sok"), "-o", out, "--force"});
  ASSERT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_TRUE(test::file_exists(out + "/zarr.json"));
  EXPECT_FALSE(test::file_exists(out + "/.zgroup"));  // replaced whole, not merged
  for (const auto& n : test::list_dir(d.path()))
    EXPECT_TRUE(n == "a.sok" || n == "a.ome.zarr" || n == "a.xml") << "left " << n;
}

// A killed export leaves its temporary tree; the next export to the same place removes it.
TEST(ZarrExport, AKilledExportsTreeIsRemovedByTheNextOne) {
  TempDir d;
  convert(cases()[1], d.file("a.sok"));
  const std::string stale = d.file(".a.ome.zarr.tmp.4194305.0badf00d");  // a pid above Linux's pid_max
  ASSERT_EQ(test::run_command("mkdir -p " + test::shell_quote(stale + "/0/c")).exit_code, 0);
  test::write_file(stale + "/zarr.json", "{}", 2);
  ASSERT_EQ(test::run_sokudo({"export", d.file("a.sok"), "-o", d.file("a.ome.zarr"), "-q"}).exit_code, 0);
  EXPECT_FALSE(test::file_exists(stale));
  EXPECT_TRUE(test::file_exists(d.file("a.ome.zarr/zarr.json")));
  // Killed between moving the old export aside and publishing the new one (--force): the next
  // run puts the old one back instead of deleting the only copy.
  const std::string old = d.file(".b.ome.zarr.tmp.4194305.0badf00d.old");
  ASSERT_EQ(
      test::run_command("cp -r " + test::shell_quote(d.file("a.ome.zarr")) + " " + test::shell_quote(old)).exit_code,
      0);
  auto r = test::run_sokudo({"export", d.file("a.sok"), "-o", d.file("b.ome.zarr"), "-q"});
  EXPECT_EQ(r.exit_code, 4) << r.err;  // the restored export is there, so without --force: refused
  EXPECT_TRUE(test::file_exists(d.file("b.ome.zarr/zarr.json")));
  EXPECT_FALSE(test::file_exists(old));
}

TEST(ZarrExport, ShardShapeIsCheckedAndHonoured) {
  TempDir d;
  convert(cases()[0], d.file("a.sok"));
  for (const char* bad : {"30x32x64", "0x32x64", "32x32", "32x32x64x1", "axbxc", "32x-32x64"}) {
    auto r = test::run_sokudo({"export", d.file("a.sok"), "-o", d.file("b.ome.zarr"), "--shard", bad});
    EXPECT_EQ(r.exit_code, 1) << bad << ": " << r.err;
    EXPECT_NE(r.err.find("--shard"), std::string::npos) << bad << ": " << r.err;
    EXPECT_FALSE(test::file_exists(d.file("b.ome.zarr"))) << bad;
  }
  // One brick per shard: as many shard files as chunks with data, and still exact.
  auto r = test::run_sokudo({"export", d.file("a.sok"), "-o", d.file("c.ome.zarr"), "--shard", "32x32x64"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(summary_count(r.out, "shards"), summary_count(r.out, "copied") + summary_count(r.out, "encoded")) << r.out;
  auto c = test::run_python("zarr_reference.py",
                            {"check", test::sokudo_bin(), d.file("a.sok"), d.file("c.ome.zarr"), d.path()});
  EXPECT_EQ(c.exit_code, 0) << c.out << c.err;
}

// --pack (chunks back to back) and --no-verify (payloads copied unread) change how, not what.
TEST(ZarrExport, PackedAndUnverifiedExportsAreTheSameArrays) {
  TempDir d;
  convert(cases()[0], d.file("a.sok"));
  for (const std::vector<std::string>& flags : std::vector<std::vector<std::string>>{{"--pack"}, {"--no-verify"}}) {
    SCOPED_TRACE(flags[0]);
    std::vector<std::string> args = {"export", d.file("a.sok"), "-o", d.file("p.ome.zarr"), "--force"};
    args.insert(args.end(), flags.begin(), flags.end());
    auto r = test::run_sokudo(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    auto c = test::run_python("zarr_reference.py",
                              {"check", test::sokudo_bin(), d.file("a.sok"), d.file("p.ome.zarr"), d.path()});
    EXPECT_EQ(c.exit_code, 0) << c.out << c.err;
  }
}

TEST(ZarrExport, BigDataViewerSidecarForV2) {
  TempDir d;
  convert(cases()[1], d.file("t1.sok"));  // 128 x 128 x 62, 2 x 2 x 3 mm
  auto r = test::run_sokudo({"export", d.file("t1.sok"), "-o", d.file("t1.ome.zarr"), "--zarr", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto bytes = test::read_file(d.file("t1.xml"));
  const std::string xml(bytes.begin(), bytes.end());
  EXPECT_NE(xml.find("<ImageLoader format=\"bdv.ome.zarr\""), std::string::npos) << xml;
  EXPECT_NE(xml.find("<zarr type=\"relative\">t1.ome.zarr</zarr>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<size>128 128 62</size>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<size>2 2 3</size>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<unit>millimeter</unit>"), std::string::npos) << xml;
  auto v3 = test::run_sokudo({"export", d.file("t1.sok"), "-o", d.file("v3.ome.zarr")});
  ASSERT_EQ(v3.exit_code, 0) << v3.err;
  EXPECT_FALSE(test::file_exists(d.file("v3.xml")));
  EXPECT_NE(v3.out.find("--zarr 2 for BigDataViewer"), std::string::npos) << v3.out;
  // Someone else's t1.xml is not replaced without --force (and nothing else is written).
  ASSERT_EQ(test::run_command("rm -r " + test::shell_quote(d.file("t1.ome.zarr"))).exit_code, 0);
  auto again = test::run_sokudo({"export", d.file("t1.sok"), "-o", d.file("t1.ome.zarr"), "--zarr", "2"});
  EXPECT_EQ(again.exit_code, 4) << again.err;
  EXPECT_NE(again.err.find("t1.xml"), std::string::npos) << again.err;
  EXPECT_FALSE(test::file_exists(d.file("t1.ome.zarr")));
}

TEST(ZarrExport, MeshOnlyArchiveIsRefused) {
  TempDir d;
  const std::string stl = test::test_data("meshes/gearwheel.bin.stl");
  ASSERT_EQ(test::run_sokudo({"mesh", stl, "-o", d.file("m.sok"), "-q"}).exit_code, 0);
  auto r = test::run_sokudo({"export", d.file("m.sok"), "-o", d.file("m.ome.zarr")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_FALSE(test::file_exists(d.file("m.ome.zarr")));
}

}  // namespace
