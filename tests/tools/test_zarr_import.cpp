// sokudo volume on Zarr / OME-Zarr input, through the built binary. The arrays come from
// writers that are not sokudo: python3-zarr (v2, every compressor, planar and odd chunks, F
// order, big-endian, missing chunks, 4D, OME-Zarr 0.4 groups), zarrita under node (v3, unsharded)
// and tests/scripts/zarr_inputs.py's sharded v3 writer, itself checked by zarrita. Every import
// must extract to exactly the values the writer wrote.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "tests/support/test_support.h"

namespace test = sokudo::test;
using test::TempDir;

namespace {

::testing::AssertionResult write_input(const std::vector<std::string>& args) {
  auto r = test::run_python("zarr_inputs.py", args);
  if (r.exit_code != 0) return ::testing::AssertionFailure() << "zarr_inputs.py failed: " << r.out << r.err;
  return ::testing::AssertionSuccess();
}

// Imports `store` and checks that its extract equals `expect` byte for byte.
void expect_imports_to(const std::string& store, const std::string& expect, const TempDir& d,
                       const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"volume", store, "-o", d.file("in.sok"), "-q"};
  args.insert(args.end(), extra.begin(), extra.end());
  auto v = test::run_sokudo(args);
  ASSERT_EQ(v.exit_code, 0) << v.err;
  auto x = test::run_sokudo({"extract", d.file("in.sok"), "-o", d.file("out.raw")});
  ASSERT_EQ(x.exit_code, 0) << x.err;
  const auto got = test::read_file(d.file("out.raw")), want = test::read_file(expect);
  ASSERT_EQ(got.size(), want.size());
  EXPECT_TRUE(got == want) << store << ": extract differs from what the writer wrote";
}

nlohmann::json info_of(const std::string& sok) {
  auto r = test::run_sokudo({"info", sok, "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out)["objects"][0];
}

TEST(ZarrImport, V2ArraysWrittenByPythonZarr) {
  const std::vector<std::vector<std::string>> cases = {
      {"--shape", "40,50,70", "--chunks", "16,16,32", "--compressor", "zstd"},
      {"--shape", "40,50,70", "--chunks", "16,16,32", "--compressor", "blosc-lz4", "--dtype", "<i2"},
      {"--shape", "33,47,65", "--chunks", "7,9,11", "--compressor", "blosc-zstd-bitshuffle", "--dtype", "<f4"},
      {"--shape", "20,64,64", "--chunks", "1,64,64", "--compressor", "gzip"},  // planar chunks
      {"--shape", "20,30,40", "--chunks", "8,8,8", "--compressor", "zlib", "--order", "F", "--dtype", ">i2"},
      {"--shape", "20,30,40", "--chunks", "8,30,40", "--compressor", "lz4", "--dtype", "|u1"},
      {"--shape", "20,30,40", "--chunks", "8,30,40", "--compressor", "none", "--drop", "2", "--fill", "7"},
      {"--shape", "3,20,30,40", "--chunks", "1,8,30,40", "--compressor", "blosc-blosclz"},  // 4D
      {"--shape", "1,1,17,19,23", "--chunks", "1,1,5,19,23", "--compressor", "zstd"},       // t, c of size 1
  };
  for (const auto& c : cases) {
    TempDir d;
    std::vector<std::string> args = {"v2", d.file("in.zarr")};
    args.insert(args.end(), c.begin(), c.end());
    ASSERT_TRUE(write_input(args));
    SCOPED_TRACE(c[1] + " " + c[3] + " " + c[5]);
    expect_imports_to(d.file("in.zarr"), d.file("in.zarr.raw"), d);
  }
}

// The sharded v3 writer is not sokudo's: zarrita must read what it wrote, then sokudo must too.
TEST(ZarrImport, V3ShardedArraysCheckedByZarrita) {
  for (const char* comp : {"zstd", "blosc-lz4"}) {
    TempDir d;
    const std::string store = d.file("in.ome.zarr");
    ASSERT_TRUE(write_input({"v3sharded", store, "--shape", "40,50,70", "--chunks", "16,16,32", "--shard", "32,48,64",
                             "--compressor", comp, "--ome"}));
    auto z = test::run_command("node " + test::shell_quote(test::test_scripts_dir() + "/../js/zarr_dump.mjs") + " " +
                               test::shell_quote(store) + " " + test::shell_quote(d.file("dump")));
    ASSERT_EQ(z.exit_code, 0) << z.err;
    EXPECT_TRUE(test::read_file(d.file("dump/0.bin")) == test::read_file(store + ".raw")) << comp << ": zarrita";
    expect_imports_to(store, store + ".raw", d);
  }
}

TEST(ZarrImport, V3ArraysWrittenByZarrita) {
  const std::vector<std::string> codecs = {
      R"([{"name":"zstd","configuration":{"level":3,"checksum":false}}])",
      R"([{"name":"blosc","configuration":{"cname":"lz4","clevel":5,"shuffle":"shuffle","typesize":2,"blocksize":0}}])",
      R"([{"name":"blosc","configuration":{"cname":"zstd","clevel":3,"shuffle":"bitshuffle","typesize":2,"blocksize":0}}])",
  };
  for (const auto& c : codecs) {
    TempDir d;
    ASSERT_TRUE(write_input({"v2", d.file("src.zarr"), "--shape", "30,41,57", "--chunks", "30,41,57"}));  // values
    const std::string spec = R"({"shape":[30,41,57],"chunkShape":[8,16,32],"dtype":"uint16","codecs":)" + c + "}";
    auto w = test::run_command("node " + test::shell_quote(test::test_scripts_dir() + "/../js/zarr_write.mjs") + " " +
                               test::shell_quote(d.file("src.zarr.raw")) + " " + test::shell_quote(d.file("v3.zarr")) +
                               " " + test::shell_quote(spec));
    ASSERT_EQ(w.exit_code, 0) << w.err;
    SCOPED_TRACE(c);
    expect_imports_to(d.file("v3.zarr"), d.file("src.zarr.raw"), d);
  }
}

TEST(ZarrImport, OmeLevelsAndGeometry) {
  for (const char* kind : {"v2", "v3sharded"}) {
    SCOPED_TRACE(kind);
    TempDir d;
    const std::string store = d.file("img.ome.zarr");
    std::vector<std::string> args = {kind, store, "--shape", "2,40,50,70", "--chunks", "1,16,16,32", "--ome"};
    if (std::string(kind) == "v3sharded") args.insert(args.end(), {"--shard", "1,32,32,64"});
    ASSERT_TRUE(write_input(args));
    expect_imports_to(store, store + ".raw", d);
    auto o = info_of(d.file("in.sok"));
    EXPECT_EQ(o["spacing"], nlohmann::json({0.125, 0.25, 0.5}));
    EXPECT_EQ(o["origin"], nlohmann::json({30 - 0.0625, 20 - 0.125, 10 - 0.25}));  // centre -> corner
    EXPECT_EQ(o["units"], "mm");
    EXPECT_EQ(o["timesteps"], 2);
    EXPECT_EQ(o["time_step"], 2.0);
    expect_imports_to(store, store + ".level1.raw", d, {"--level", "1"});
    EXPECT_EQ(info_of(d.file("in.sok"))["spacing"], nlohmann::json({0.25, 0.5, 1.0}));
    auto r = test::run_sokudo({"volume", store, "-o", d.file("x.sok"), "--level", "2"});
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("2 levels"), std::string::npos) << r.err;
  }
}

// sokudo export, then sokudo volume on the export: the same voxels and geometry back.
TEST(ZarrImport, ExportedArchivesRoundTrip) {
  const std::string nii = test::test_data("volumes/ch2better.nii.gz");
  ASSERT_FALSE(nii.empty());
  TempDir d;
  ASSERT_EQ(test::run_sokudo({"volume", nii, "-o", d.file("a.sok"), "-q", "--empty-below", "1"}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("a.raw")}).exit_code, 0);
  for (const char* zarr : {"3", "2"}) {
    SCOPED_TRACE(zarr);
    const std::string out = d.file(std::string("v") + zarr + ".ome.zarr");
    ASSERT_EQ(test::run_sokudo({"export", d.file("a.sok"), "-o", out, "--zarr", zarr, "-q"}).exit_code, 0);
    expect_imports_to(out, d.file("a.raw"), d);
    EXPECT_EQ(info_of(d.file("in.sok"))["spacing"], info_of(d.file("a.sok"))["spacing"]);
    EXPECT_EQ(info_of(d.file("in.sok"))["origin"], info_of(d.file("a.sok"))["origin"]);
  }
}

std::string read_text(const std::string& path) {
  const auto b = test::read_file(path);
  return std::string(b.begin(), b.end());
}

void expect_refused(const test::RunResult& r, const TempDir& d, const std::string& needle, const std::string& what,
                    int code = 2) {
  EXPECT_EQ(r.exit_code, code) << what << ": " << r.err;
  EXPECT_NE(r.err.find(needle), std::string::npos) << what << ": expected '" << needle << "' in\n" << r.err;
  for (const auto& n : test::list_dir(d.path())) EXPECT_EQ(n.find(".sok"), std::string::npos) << what << ": left " << n;
}

TEST(ZarrImport, BadStoresAreRefusedNamingArrayAndChunk) {
  TempDir d;
  const std::string store = d.file("in.zarr");
  auto convert = [&] { return test::run_sokudo({"volume", store, "-o", d.file("o.sok")}); };
  ASSERT_TRUE(write_input({"v2", store, "--shape", "20,30,40", "--chunks", "8,30,40", "--compressor", "zstd"}));
  test::write_file(store + "/1/0/0", "garbage!", 8);  // a damaged chunk
  expect_refused(convert(), d, "chunk 1/0/0", "damaged v2 chunk");
  ASSERT_TRUE(write_input({"v3sharded", store, "--shape", "20,30,40", "--chunks", "8,16,32", "--shard", "16,32,64",
                           "--compressor", "zstd"}));
  auto shard = test::read_file(store + "/c/0/0/0");
  shard[shard.size() - 10] ^= 1;  // the index, caught by its CRC-32C
  test::write_file(store + "/c/0/0/0", shard.data(), shard.size());
  expect_refused(convert(), d, "CRC-32C", "damaged shard index");
  ASSERT_TRUE(write_input({"v2", store, "--shape", "20,30,40", "--chunks", "8,30,40", "--compressor", "zstd"}));
  auto meta = nlohmann::json::parse(read_text(store + "/.zarray"));
  meta["compressor"] = {{"id", "bz2"}, {"level", 1}};
  const std::string text = meta.dump();
  test::write_file(store + "/.zarray", text.data(), text.size());
  expect_refused(convert(), d, "bz2", "unsupported codec");
  ASSERT_TRUE(write_input({"v2", store, "--shape", "3,20,30,40", "--chunks", "1,8,30,40", "--ome"}));
  auto attrs = nlohmann::json::parse(read_text(store + "/.zattrs"));
  attrs["multiscales"][0]["axes"][0] = {{"name", "c"}, {"type", "channel"}};
  attrs["multiscales"][0]["datasets"][1]["path"] = "../../etc";
  const std::string a2 = attrs.dump();
  test::write_file(store + "/.zattrs", a2.data(), a2.size());
  expect_refused(convert(), d, "one channel", "3 channels");
  expect_refused(test::run_sokudo({"volume", store, "-o", d.file("o.sok"), "--level", "1"}), d, "leaves the store",
                 "dataset path outside the store");
  // Metadata a reader must not trust: wrong JSON types, chunks or shards too large to hold, a
  // chunk file larger than any encoding of its chunk (sparse, 8 GiB).
  const std::vector<std::pair<std::string, std::string>> hostile = {
      {R"({"zarr_format": "2"})", "zarr_format 2"},
      {R"([1, 2, 3])", "zarr_format 2"},
      {R"({"zarr_format": 1e300})", "zarr_format 2"},
      {R"({"zarr_format": 2, "shape": [4], "chunks": [2], "dtype": "|u1", "dimension_separator": 5})", "malformed"},
      {R"({"zarr_format": 2, "shape": [2, 2], "chunks": [1099511627776, 16777216], "dtype": "|u1",
           "compressor": null, "filters": null, "order": "C"})",
       "exceed 2 GiB"},
      {R"({"zarr_format": 2, "shape": [4, 4], "chunks": [2, 2], "dtype": "|u1", "compressor": {"id": 5},
           "filters": null, "order": "C"})",
       "malformed"},
  };
  for (const auto& [doc, needle] : hostile) {
    ASSERT_EQ(
        test::run_command("rm -rf " + test::shell_quote(store) + " && mkdir -p " + test::shell_quote(store)).exit_code,
        0);
    test::write_file(store + "/.zarray", doc.data(), doc.size());
    expect_refused(convert(), d, needle, doc);
  }
  ASSERT_EQ(
      test::run_command("rm -rf " + test::shell_quote(store) + " && mkdir -p " + test::shell_quote(store)).exit_code,
      0);
  const std::string v3 = R"({"zarr_format": 3, "node_type": "array", "shape": [64, 64], "data_type": "uint8",
      "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": [8192, 8192]}}, "fill_value": 0,
      "codecs": [{"name": "sharding_indexed", "configuration": {"chunk_shape": [1, 1],
        "codecs": [{"name": "bytes"}], "index_codecs": [{"name": "bytes"}, {"name": "crc32c"}]}}]})";
  test::write_file(store + "/zarr.json", v3.data(), v3.size());
  expect_refused(convert(), d, "2^24 inner chunks", "a shard of 2^26 chunks");
  ASSERT_TRUE(write_input({"v2", store, "--shape", "20,30,40", "--chunks", "8,30,40", "--compressor", "zstd"}));
  ASSERT_EQ(test::run_command("truncate -s 8G " + test::shell_quote(store + "/1/0/0")).exit_code, 0);
  expect_refused(convert(), d, "more than any encoding", "an 8 GiB chunk file");
  ASSERT_EQ(test::run_command("mkdir -p " + test::shell_quote(d.file("empty.zarr"))).exit_code, 0);
  expect_refused(test::run_sokudo({"volume", d.file("empty.zarr"), "-o", d.file("o.sok")}), d, "not a Zarr store",
                 "a directory that is not Zarr");
}

}  // namespace
