// The Zarr building blocks in formats/io: CRC-32C against RFC 3720's vectors and a bitwise
// reference, the shard index (round trip, damage, chunks outside the shard), the array metadata
// both versions write, and the OME-NGFF multiscales.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "formats/io/crc32c.h"
#include "formats/io/ome_ngff.h"
#include "formats/io/zarr_array.h"
#include "formats/io/zarr_shard.h"

namespace sokudo {
namespace {

uint32_t crc32c_bitwise(const unsigned char* p, size_t n) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
  }
  return ~c;
}

TEST(ZarrFormat, Crc32cMatchesRfc3720AndABitwiseReference) {
  EXPECT_EQ(crc32c("123456789", 9), 0xE3069283u);
  std::vector<unsigned char> b(32, 0);
  EXPECT_EQ(crc32c(b.data(), 32), 0x8A9136AAu);
  std::fill(b.begin(), b.end(), 0xFF);
  EXPECT_EQ(crc32c(b.data(), 32), 0x62A8AB43u);
  for (int i = 0; i < 32; ++i) b[i] = (unsigned char)i;
  EXPECT_EQ(crc32c(b.data(), 32), 0x46DD794Eu);
  std::mt19937 rng(7);
  std::vector<unsigned char> r(203);
  for (auto& x : r) x = (unsigned char)rng();
  for (size_t off = 0; off < 4; ++off)  // every alignment and tail length of the 4-byte loop
    for (size_t n = 0; n + off <= r.size(); n += 13)
      ASSERT_EQ(crc32c(r.data() + off, n), crc32c_bitwise(r.data() + off, n)) << off << " " << n;
}

TEST(ZarrFormat, ShardIndexRoundTripsAndRefusesDamage) {
  std::vector<ZarrShardEntry> e(6);
  e[0] = {0, 100};
  e[2] = {100, 50};
  e[5] = {150, 10};
  const uint64_t data = 160, size = data + zarr_shard_index_bytes(e.size());
  std::vector<unsigned char> tail(zarr_shard_index_bytes(e.size()));
  encode_zarr_shard_index(e, tail.data());
  auto back = decode_zarr_shard_index(tail, e.size(), size, "s");
  ASSERT_TRUE(back) << back.status().message();
  for (size_t i = 0; i < e.size(); ++i) {
    EXPECT_EQ((*back)[i].offset, e[i].offset);
    EXPECT_EQ((*back)[i].nbytes, e[i].nbytes);
  }
  EXPECT_TRUE((*back)[1].missing());
  auto flipped = tail;
  flipped[17] ^= 1;
  auto bad = decode_zarr_shard_index(flipped, e.size(), size, "s");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.status().code(), ErrorCode::kFormat);
  EXPECT_NE(bad.status().message().find("CRC-32C"), std::string::npos);
  auto outside = decode_zarr_shard_index(tail, e.size(), size - 1, "shard c/0/0/0");  // chunk 5 ends past the data
  ASSERT_FALSE(outside);
  EXPECT_EQ(outside.status().code(), ErrorCode::kFormat);
  EXPECT_NE(outside.status().message().find("shard c/0/0/0"), std::string::npos);
  EXPECT_FALSE(decode_zarr_shard_index(tail, e.size(), 10, "s"));  // smaller than its own index
}

TEST(ZarrFormat, ArrayMetadataOfBothVersions) {
  ZarrArraySpec s;
  s.shape = {62, 128, 128};
  s.chunk_shape = {32, 32, 64};
  s.shard_shape = {64, 128, 128};
  s.dtype = DType::kI16;
  s.fill_bits = 0xFFFF;
  s.dimension_names = {"z", "y", "x"};
  auto v3 = zarr_v3_array_metadata(s);
  EXPECT_EQ(v3["data_type"], "int16");
  EXPECT_EQ(v3["fill_value"], -1);  // sign-extended from the bit pattern
  EXPECT_EQ(v3["chunk_grid"]["configuration"]["chunk_shape"], nlohmann::json({64, 128, 128}));
  const auto& sh = v3["codecs"][0];
  EXPECT_EQ(sh["name"], "sharding_indexed");
  EXPECT_EQ(sh["configuration"]["chunk_shape"], nlohmann::json({32, 32, 64}));
  EXPECT_EQ(sh["configuration"]["codecs"][1]["name"], "zstd");
  EXPECT_EQ(sh["configuration"]["index_codecs"][1]["name"], "crc32c");
  EXPECT_EQ(sh["configuration"]["index_location"], "end");
  auto v2 = zarr_v2_array_metadata(s);
  EXPECT_EQ(v2["dtype"], "<i2");
  EXPECT_EQ(v2["chunks"], nlohmann::json({32, 32, 64}));
  EXPECT_EQ(v2["compressor"]["id"], "zstd");
  EXPECT_EQ(v2["dimension_separator"], "/");
  EXPECT_EQ(zarr_v2_dtype(DType::kU8), "|u1");
  const float nan = std::nanf("");
  uint32_t nan_bits;
  std::memcpy(&nan_bits, &nan, 4);
  EXPECT_EQ(zarr_fill_value(DType::kF32, nan_bits), "NaN");
  EXPECT_EQ(zarr_fill_value(DType::kU16, 0x1234), 0x1234);
  const uint64_t c[3] = {1, 2, 3};
  EXPECT_EQ(zarr_chunk_key(3, c), "c/1/2/3");
  EXPECT_EQ(zarr_chunk_key(2, c), "1/2/3");
}

TEST(ZarrFormat, MultiscalesOfBothVersions) {
  OmeMultiscale m{"head", {{"z", "space", "millimeter"}, {"y", "space", ""}}, {{"0", {2, 1}, {1, 0.5}}}, "mean"};
  auto v4 = ome_multiscales(m, "0.4");
  EXPECT_EQ(v4[0]["version"], "0.4");
  EXPECT_EQ(v4[0]["axes"][0]["unit"], "millimeter");
  EXPECT_FALSE(v4[0]["axes"][1].contains("unit"));
  EXPECT_EQ(v4[0]["datasets"][0]["coordinateTransformations"][0]["scale"], nlohmann::json({2, 1}));
  auto v5 = ome_v05_attributes(m);
  EXPECT_EQ(v5["ome"]["version"], "0.5");
  EXPECT_FALSE(v5["ome"]["multiscales"][0].contains("version"));
  EXPECT_EQ(ome_space_unit("um"), "micrometer");
  EXPECT_EQ(ome_space_unit("furlong"), "");
}

}  // namespace
}  // namespace sokudo

namespace sokudo {
namespace {

TEST(ZarrFormat, TransposeBecomesStrides) {
  // Stored axis i is array axis order[i]: order [2, 0, 1] stores x slowest, then z, then y.
  auto c = parse_zarr_v3_codecs(nlohmann::json::parse(R"([{"name": "transpose", "configuration": {"order": [2, 0, 1]}},
                                                          {"name": "bytes", "configuration": {"endian": "big"}},
                                                          {"name": "zstd", "configuration": {"level": 1}}])"),
                                3, "a");
  ASSERT_TRUE(c) << c.status().message();
  EXPECT_TRUE(c->big_endian);
  ASSERT_EQ(c->byte_codecs.size(), 1u);
  const auto s = zarr_chunk_strides({4, 5, 6}, c->order);  // z, y, x sizes
  EXPECT_EQ(s, (std::vector<uint64_t>{5, 1, 20}));         // y fastest, then z (5), then x (4 * 5)
  EXPECT_FALSE(
      parse_zarr_v3_codecs(nlohmann::json::parse(R"([{"name": "transpose", "configuration": {"order": [0, 0, 1]}},
                                                             {"name": "bytes"}])"),
                           3, "a"));
  auto unknown = parse_zarr_v3_codecs(nlohmann::json::parse(R"([{"name": "bytes"}, {"name": "bz2"}])"), 3, "arr");
  ASSERT_FALSE(unknown);
  EXPECT_EQ(unknown.status().code(), ErrorCode::kUnsupported);
  EXPECT_NE(unknown.status().message().find("bz2"), std::string::npos);
}

TEST(ZarrFormat, ParsesArraysOfBothVersions) {
  auto v2 = parse_zarr_v2_array(nlohmann::json::parse(R"({"zarr_format": 2, "shape": [3, 4, 5], "chunks": [1, 4, 5],
      "dtype": ">i2", "compressor": {"id": "blosc", "cname": "lz4"}, "fill_value": null, "order": "F",
      "filters": null})"),
                                "a2");
  ASSERT_TRUE(v2) << v2.status().message();
  EXPECT_EQ(v2->dtype, DType::kI16);
  EXPECT_TRUE(v2->codecs.big_endian);
  EXPECT_EQ(v2->separator, '.');
  const uint64_t c[3] = {1, 2, 3};
  EXPECT_EQ(zarr_file_key(*v2, c), "1.2.3");
  EXPECT_EQ(zarr_chunk_strides(v2->chunk_shape, v2->codecs.order), (std::vector<uint64_t>{1, 1, 4}));  // F order
  ZarrArraySpec s;
  s.shape = {62, 128, 128};
  s.chunk_shape = {32, 32, 64};
  s.shard_shape = {64, 128, 128};
  s.dtype = DType::kU16;
  auto v3 = parse_zarr_v3_array(zarr_v3_array_metadata(s), "a3");  // what sokudo writes, it reads
  ASSERT_TRUE(v3) << v3.status().message();
  EXPECT_EQ(v3->shard_shape, s.shard_shape);
  EXPECT_EQ(v3->chunk_shape, s.chunk_shape);
  EXPECT_TRUE(v3->index_crc);
  EXPECT_EQ(zarr_file_key(*v3, c), "c/1/2/3");
  for (const char* bad : {R"({"zarr_format": 2, "shape": [3, 4], "chunks": [1, 0], "dtype": "<u1"})",
                          R"({"zarr_format": 2, "shape": [3, 4], "chunks": [1, 4], "dtype": "|b1"})",
                          R"({"zarr_format": 2, "shape": [3, 4], "chunks": [1, 4], "dtype": "<u2",
                              "filters": [{"id": "delta"}]})"})
    EXPECT_FALSE(parse_zarr_v2_array(nlohmann::json::parse(bad), "x")) << bad;
}

}  // namespace
}  // namespace sokudo
