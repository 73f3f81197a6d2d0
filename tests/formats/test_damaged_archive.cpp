// Damaged volume archives: bit flips in the header, the directory and brick payloads, records
// pointing past the end or at each other, zstd frames that lie about their size, truncation.
// Header / table / section checksums on a small hand-made archive: test_archive.cpp.
//
// Expected behaviour: a damaged header or table is refused on open with a message saying which
// checksum failed; a damaged payload leaves the archive readable, the one brick fails to decode
// (kChecksum, naming it), every other brick still decodes, and `sokudo verify` lists it (exit 3).
#include <gtest/gtest.h>

#include <zstd.h>

#include <cstring>
#include <set>

#include "formats/archive/archive_reader.h"
#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "formats/archive/volume_view.h"
#include "tests/support/archive_surgery.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

// A 100x70x40 u8 volume: zeros (empty or constant bricks) below z=16, a gradient with a bright
// block above (stored, zstd), two LOD levels at least.
std::string make_volume_archive(const TempDir& d, const std::string& extra_codec = "zstd") {
  const int X = 100, Y = 70, Z = 40;
  std::vector<uint8_t> v(size_t(X) * Y * Z);
  for (int z = 0; z < Z; ++z)
    for (int y = 0; y < Y; ++y)
      for (int x = 0; x < X; ++x) v[(size_t(z) * Y + y) * X + x] = z < 16 ? 0 : uint8_t((x * 3 + y * 5 + z * 7) & 255);
  test::write_file(d.file("in.raw"), v.data(), v.size());
  const std::string out = d.file("v.sok");
  auto r = test::run_sokudo(
      {"volume", d.file("in.raw"), "--dims", "100,70,40", "--dtype", "u8", "--codec", extra_codec, "-q", "-o", out});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return out;
}

Status open_volume_archive(const std::string& path) {
  auto a = Archive::open(path);
  if (!a) return a.status();
  auto v = VolumeView::open(**a, 0);
  if (!v) return v.status();
  return Status::ok();
}

// The first stored brick of level 0: (directory section, index).
std::pair<uint32_t, uint64_t> first_stored(const test::ArchiveBytes& a) {
  for (uint32_t s : a.sections_of_type(uint32_t(sok::SectionType::kBrickDirectory))) {
    for (uint64_t i = 0; i < a.section(s).count; ++i) {
      if (a.brick(s, i).state == uint8_t(sok::BrickState::kStored)) return {s, i};
    }
  }
  ADD_FAILURE() << "no stored brick";
  return {0, 0};
}

}  // namespace

TEST(DamagedArchive, HeaderBitFlipsAreRefusedNamingTheHeaderChecksum) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  const auto good = test::load_archive(path);
  for (size_t byte = 0; byte < sizeof(sok::FileHeader); ++byte) {
    auto a = good;
    a.bytes[byte] ^= uint8_t(1u << (byte % 8));
    test::save_archive(path, a);
    auto r = Archive::open(path);
    ASSERT_FALSE(r.is_ok()) << "flip at header byte " << byte << " was accepted";
    const std::string& m = r.status().message();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    if (byte >= 16) {  // after magic, version and header size: only the checksum can tell
      EXPECT_EQ(r.status().code(), ErrorCode::kChecksum) << "byte " << byte << ": " << m;
      EXPECT_NE(m.find("header checksum"), std::string::npos) << m;
    }
  }
}

TEST(DamagedArchive, DirectoryBitFlipsAreRefusedNamingTheSection) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  const auto good = test::load_archive(path);
  const auto dirs = good.sections_of_type(uint32_t(sok::SectionType::kBrickDirectory));
  ASSERT_GE(dirs.size(), 2u);
  for (uint32_t s : dirs) {
    const auto rec = good.section(s);
    for (uint64_t off : {uint64_t(0), rec.size / 2, rec.size - 1}) {
      auto a = good;
      a.bytes[rec.offset + off] ^= 0x10;
      test::save_archive(path, a);
      auto r = Archive::open(path);
      ASSERT_FALSE(r.is_ok());
      EXPECT_EQ(r.status().code(), ErrorCode::kChecksum);
      EXPECT_NE(r.status().message().find("section " + std::to_string(s)), std::string::npos) << r.status().message();
      EXPECT_NE(r.status().message().find("checksum mismatch"), std::string::npos) << r.status().message();
    }
  }
}

namespace {

// A small mesh archive (a 12x12 grid of quads, two parts) with tables of several records each.
std::string make_mesh_archive(const TempDir& d) {
  std::string obj;
  for (int part = 0; part < 2; ++part) {
    obj += "g part" + std::to_string(part) + "\n";
    const int base = part * 169;
    for (int y = 0; y <= 12; ++y)
      for (int x = 0; x <= 12; ++x)
        obj += "v " + std::to_string(x) + " " + std::to_string(y) + " " + std::to_string(part * 3 + (x * y) % 3) + "\n";
    for (int y = 0; y < 12; ++y)
      for (int x = 0; x < 12; ++x) {
        const int a = base + y * 13 + x + 1;
        obj += "f " + std::to_string(a) + " " + std::to_string(a + 1) + " " + std::to_string(a + 14) + " " +
               std::to_string(a + 13) + "\n";
      }
  }
  test::write_file(d.file("m.obj"), obj.data(), obj.size());
  const std::string out = d.file("m.sok");
  auto r =
      test::run_sokudo({"mesh", d.file("m.obj"), "-o", out, "-q", "--max-vertices", "32", "--max-triangles", "32"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return out;
}

Status open_mesh_archive(const std::string& path) {
  auto a = Archive::open(path);
  if (!a) return a.status();
  auto m = MeshView::open(**a, 0);
  if (!m) return m.status();
  return Status::ok();
}

}  // namespace

TEST(DamagedArchive, MeshTableBitFlipsAreRefusedNamingTheSection) {
  TempDir d;
  const std::string path = make_mesh_archive(d);
  const auto good = test::load_archive(path);
  ASSERT_TRUE(open_mesh_archive(path).is_ok());
  for (auto type : {sok::MeshSection::kMeshParts, sok::MeshSection::kMeshPages, sok::MeshSection::kMeshlets}) {
    const auto secs = good.sections_of_type(uint32_t(type));
    ASSERT_EQ(secs.size(), 1u) << uint32_t(type);
    const auto rec = good.section(secs[0]);
    ASSERT_GE(rec.count, 2u) << uint32_t(type);
    for (uint64_t off : {uint64_t(0), rec.size / 2, rec.size - 1}) {
      auto a = good;
      a.bytes[rec.offset + off] ^= 0x04;
      test::save_archive(path, a);
      auto r = Archive::open(path);
      ASSERT_FALSE(r.is_ok()) << uint32_t(type) << " at " << off;
      EXPECT_EQ(r.status().code(), ErrorCode::kChecksum);
      EXPECT_NE(r.status().message().find("section " + std::to_string(secs[0])), std::string::npos)
          << r.status().message();
      EXPECT_NE(r.status().message().find("checksum mismatch"), std::string::npos) << r.status().message();
      auto info = test::run_sokudo({"info", path});
      EXPECT_EQ(info.exit_code, 3) << info.err;
      EXPECT_NE(info.err.find("checksum mismatch"), std::string::npos) << info.err;
    }
  }
}

// Table damage behind valid checksums (rehashed): counts, ranges and offsets that do not hold
// together are refused by MeshView::open with the record named.
TEST(DamagedArchive, InconsistentMeshTablesAreRefusedByTheValidator) {
  TempDir d;
  const std::string path = make_mesh_archive(d);
  const auto good = test::load_archive(path);
  const uint32_t pages = good.sections_of_type(uint32_t(sok::MeshSection::kMeshPages))[0];
  const uint32_t meshlets = good.sections_of_type(uint32_t(sok::MeshSection::kMeshlets))[0];
  const uint32_t parts = good.sections_of_type(uint32_t(sok::MeshSection::kMeshParts))[0];
  struct Case {
    const char* what;
    uint32_t section;
    size_t field;  // byte offset inside the first record
    uint64_t value;
    int width;
    const char* expect;
  };
  const Case cases[] = {
      {"page offset past the end", pages, offsetof(sok::MeshPageRecord, offset), uint64_t(1) << 40, 8,
       "page 0: payload"},
      {"page offset misaligned", pages, offsetof(sok::MeshPageRecord, offset), 4097, 8, "misaligned"},
      {"page vertex count huge", pages, offsetof(sok::MeshPageRecord, vertex_count), 0x20000000, 4, "page 0"},
      {"page unknown codec", pages, offsetof(sok::MeshPageRecord, codec), 9, 1, "unknown codec"},
      {"meshlet vertex count zero", meshlets, offsetof(sok::MeshletRecord, vertex_count), 0, 2, "meshlet 0"},
      {"meshlet on another page", meshlets, offsetof(sok::MeshletRecord, page), 7, 4, "meshlet 0"},
      {"part page range overflowing", parts, offsetof(sok::MeshPartRecord, page_count), 0xffffffffu, 4, "part 0"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    auto a = good;
    std::memcpy(&a.bytes[a.section(c.section).offset + c.field], &c.value, size_t(c.width));
    a.rehash();
    test::save_archive(path, a);
    Status st = open_mesh_archive(path);
    ASSERT_FALSE(st.is_ok());
    EXPECT_NE(st.message().find(c.expect), std::string::npos) << st.message();
    EXPECT_NE(st.message().find(path), std::string::npos) << st.message();
    auto info = test::run_sokudo({"info", path});
    EXPECT_EQ(info.exit_code, 2)
        << info.err;  // info cannot open it: exactly 2, never a crash or a sanitizer finding (86)
  }
}

TEST(DamagedArchive, LevelTableBitFlipIsRefused) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  auto a = test::load_archive(path);
  const auto lt = a.sections_of_type(uint32_t(sok::SectionType::kLevelTable));
  ASSERT_EQ(lt.size(), 1u);
  a.bytes[a.section(lt[0]).offset + 9] ^= 1;
  test::save_archive(path, a);
  auto r = Archive::open(path);
  ASSERT_FALSE(r.is_ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kChecksum);
}

TEST(DamagedArchive, PayloadBitFlipFailsOnlyThatBrickAndVerifyListsIt) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  auto a = test::load_archive(path);
  const auto [sec, index] = first_stored(a);
  const auto e = a.brick(sec, index);
  a.bytes[e.offset + e.stored_size / 2] ^= 0x01;
  test::save_archive(path, a);

  auto ar = Archive::open(path);
  ASSERT_TRUE(ar.is_ok()) << ar.status().to_string();  // payloads are checked when decoded
  auto v = VolumeView::open(**ar, 0);
  ASSERT_TRUE(v.is_ok()) << v.status().to_string();
  std::vector<unsigned char> buf(v->brick_bytes());
  int bad = 0, good = 0;
  for (uint32_t l = 0; l < v->levels(); ++l) {
    for (uint64_t i = 0; i < v->bricks(0, l).size(); ++i) {
      Status s = v->decode_brick(0, l, i, buf.data());
      if (s.is_ok()) {
        ++good;
        continue;
      }
      ++bad;
      EXPECT_EQ(v->level(0, l).directory_section, sec);
      EXPECT_EQ(i, index);
      EXPECT_EQ(s.code(), ErrorCode::kChecksum);
      EXPECT_NE(s.message().find("brick " + std::to_string(index)), std::string::npos) << s.message();
      EXPECT_NE(s.message().find("payload checksum mismatch"), std::string::npos) << s.message();
    }
  }
  EXPECT_EQ(bad, 1);
  EXPECT_GT(good, 0);

  auto r = test::run_sokudo({"verify", path});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("BAD"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("brick " + std::to_string(index)), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1 problem(s)"), std::string::npos) << r.err;
}

TEST(DamagedArchive, PayloadBitFlipsAtManyPlacesAreAllCaught) {
  TempDir d;
  const std::string path = make_volume_archive(d, "none");
  const auto good = test::load_archive(path);
  const auto [sec, index] = first_stored(good);
  const auto e = good.brick(sec, index);
  for (uint64_t off = 0; off < e.stored_size; off += 4099) {
    auto a = good;
    a.bytes[e.offset + off] ^= uint8_t(0x80 >> (off % 8));
    test::save_archive(path, a);
    auto ar = Archive::open(path);
    ASSERT_TRUE(ar.is_ok());
    auto v = VolumeView::open(**ar, 0);
    ASSERT_TRUE(v.is_ok());
    std::vector<unsigned char> buf(v->brick_bytes());
    EXPECT_EQ(v->decode_brick(0, 0, index, buf.data()).code(), ErrorCode::kChecksum) << "offset " << off;
  }
}

TEST(DamagedArchive, BrickOffsetsAndSizesPastTheEndAreRefused) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  const auto good = test::load_archive(path);
  const auto [sec, index] = first_stored(good);
  const uint64_t toc = good.header().toc_offset;
  struct Case {
    const char* what;
    uint64_t offset;
    uint32_t size;
  };
  const Case cases[] = {
      {"offset at the table of contents", toc / 4096 * 4096 + 4096, 16},
      {"offset far past the end", uint64_t(1) << 40, 16},
      {"offset that wraps around", ~uint64_t(4095), 8192},
      {"size past the end", 4096, UINT32_MAX},
      {"offset zero", 0, 16},
      {"unaligned offset", 4097, 16},
  };
  for (const auto& c : cases) {
    auto a = good;
    auto e = a.brick(sec, index);
    e.offset = c.offset;
    e.stored_size = c.size;
    a.set_brick(sec, index, e);
    a.rehash();
    test::save_archive(path, a);
    Status s = open_volume_archive(path);
    ASSERT_FALSE(s.is_ok()) << c.what;
    EXPECT_EQ(s.code(), ErrorCode::kFormat) << c.what;
    EXPECT_NE(s.message().find("brick " + std::to_string(index)), std::string::npos) << c.what << ": " << s.message();
    EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
  }
}

// Tables are read in place as arrays of records: a section moved off its 64-byte boundary (its
// bytes still inside the table area, checksums recomputed) is refused on open, for volume
// directories and mesh tables alike (fuzz mesh_tables found a page table read misaligned).
TEST(DamagedArchive, SectionsOffTheirAlignmentAreRefused) {
  TempDir d;
  for (const bool mesh : {false, true}) {
    SCOPED_TRACE(mesh ? "mesh page table" : "brick directory");
    const std::string path = mesh ? make_mesh_archive(d) : make_volume_archive(d);
    const auto good = test::load_archive(path);
    const uint32_t type = mesh ? uint32_t(sok::MeshSection::kMeshPages) : uint32_t(sok::SectionType::kBrickDirectory);
    const uint32_t sec = good.sections_of_type(type)[0];
    for (uint64_t shift : {uint64_t(4), uint64_t(8), uint64_t(32)}) {
      auto a = good;
      auto s = a.section(sec);
      s.offset -= shift;  // the bytes before it belong to the previous table or the header padding
      a.set_section(sec, s);
      a.rehash();
      test::save_archive(path, a);
      auto r = Archive::open(path);
      ASSERT_FALSE(r.is_ok()) << "shift " << shift;
      EXPECT_NE(r.status().message().find("section " + std::to_string(sec) + " at offset " + std::to_string(s.offset) +
                                          " is not a multiple of 64"),
                std::string::npos)
          << r.status().message();
    }
  }
}

TEST(DamagedArchive, SectionsPastTheEndAreRefused) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  const auto good = test::load_archive(path);
  const auto dirs = good.sections_of_type(uint32_t(sok::SectionType::kBrickDirectory));
  const uint64_t size = good.bytes.size();
  const std::pair<uint64_t, uint64_t> cases[] = {
      {size, 64}, {size - 64, 128}, {uint64_t(1) << 62, 64}, {~uint64_t(63), 128}, {0, 64}};
  for (const auto& [off, sz] : cases) {
    auto a = good;
    auto s = a.section(dirs[0]);
    s.offset = off;
    s.size = sz;
    s.count = sz / s.stride;
    a.set_section(dirs[0], s);
    a.rehash();
    test::save_archive(path, a);
    Status st = open_volume_archive(path);
    ASSERT_FALSE(st.is_ok()) << "section at " << off << " size " << sz;
    EXPECT_NE(st.message().find("section " + std::to_string(dirs[0])), std::string::npos) << st.message();
  }
  // count x stride overflowing 64 bits.
  auto a = good;
  auto s = a.section(dirs[0]);
  s.count = (uint64_t(1) << 58) + 1;
  s.size = s.count * s.stride;  // wraps
  a.set_section(dirs[0], s);
  a.rehash();
  test::save_archive(path, a);
  EXPECT_EQ(open_volume_archive(path).code(), ErrorCode::kFormat);
}

TEST(DamagedArchive, TableOfContentsPastTheEndIsRefused) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  const auto good = test::load_archive(path);
  for (uint64_t toc : {good.bytes.size() - 8, uint64_t(1) << 63, uint64_t(0)}) {
    auto a = good;
    auto h = a.header();
    h.toc_offset = toc;
    h.header_checksum = 0;
    h.header_checksum = checksum64(&h, sizeof h);
    std::memcpy(a.bytes.data(), &h, sizeof h);
    test::save_archive(path, a);
    auto r = Archive::open(path);
    ASSERT_FALSE(r.is_ok());
    EXPECT_EQ(r.status().code(), ErrorCode::kFormat);
    EXPECT_NE(r.status().message().find("table of contents"), std::string::npos) << r.status().message();
  }
}

TEST(DamagedArchive, OverlappingPayloadsAreListedByVerify) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  auto a = test::load_archive(path);
  // Point a second stored brick at the first one's payload (checksum adjusted: only the overlap
  // itself is wrong).
  std::vector<std::pair<uint32_t, uint64_t>> stored;
  for (uint32_t s : a.sections_of_type(uint32_t(sok::SectionType::kBrickDirectory)))
    for (uint64_t i = 0; i < a.section(s).count; ++i)
      if (a.brick(s, i).state == uint8_t(sok::BrickState::kStored)) stored.push_back({s, i});
  ASSERT_GE(stored.size(), 2u);
  const auto first = a.brick(stored[0].first, stored[0].second);
  auto second = a.brick(stored[1].first, stored[1].second);
  second.offset = first.offset;
  second.stored_size = first.stored_size;
  second.checksum = first.checksum;
  a.set_brick(stored[1].first, stored[1].second, second);
  a.rehash();
  test::save_archive(path, a);
  EXPECT_TRUE(open_volume_archive(path).is_ok());  // aliasing is safe to read; verify reports it
  auto r = test::run_sokudo({"verify", path});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("overlaps"), std::string::npos) << r.err;
}

// A volume archive with a mesh appended (the bunny: many pages), or "" without the shared data.
std::string make_volume_and_mesh_archive(const TempDir& d) {
  const std::string bunny = test::test_data("meshes/glmark2_bunny.obj");
  if (bunny.empty()) return "";
  const std::string path = make_volume_archive(d);
  auto r = test::run_sokudo({"mesh", bunny, "-o", path, "--append", "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(test::run_sokudo({"verify", "-q", path}).exit_code, 0);
  return path;
}

uint32_t mesh_pages_section(const test::ArchiveBytes& a) {
  const auto s = a.sections_of_type(uint32_t(sok::MeshSection::kMeshPages));
  EXPECT_EQ(s.size(), 1u);
  return s.empty() ? 0 : s[0];
}

TEST(DamagedArchive, MeshPageOverlappingABrickIsListedByVerify) {
  TempDir d;
  const std::string path = make_volume_and_mesh_archive(d);
  if (path.empty()) FAIL() << "tests/data/meshes missing";
  auto a = test::load_archive(path);
  const auto [bs, bi] = first_stored(a);
  const auto brick = a.brick(bs, bi);
  const uint32_t ps = mesh_pages_section(a);
  ASSERT_GE(a.section(ps).count, 3u);
  // Page 2 now starts inside the brick's payload; its size keeps it inside the payload area.
  auto page = a.record<sok::MeshPageRecord>(ps, 2);
  page.offset = brick.offset;
  a.set_record(ps, 2, page);
  a.rehash();
  test::save_archive(path, a);
  auto r = test::run_sokudo({"verify", path});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("overlaps"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("mesh 'mesh' page 2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("level 0 brick " + std::to_string(bi)), std::string::npos) << r.err;
}

TEST(DamagedArchive, MeshPagesSharingAPayloadAreListedByVerify) {
  TempDir d;
  const std::string path = make_volume_and_mesh_archive(d);
  if (path.empty()) FAIL() << "tests/data/meshes missing";
  auto a = test::load_archive(path);
  const uint32_t ps = mesh_pages_section(a);
  ASSERT_GE(a.section(ps).count, 3u);
  // Page 2 aliases page 1's payload exactly (checksum and layout too): it still decodes, so only
  // the overlap check can tell.
  const auto one = a.record<sok::MeshPageRecord>(ps, 1);
  auto two = a.record<sok::MeshPageRecord>(ps, 2);
  two.offset = one.offset;
  two.stored_size = one.stored_size;
  two.checksum = one.checksum;
  a.set_record(ps, 2, two);
  a.rehash();
  test::save_archive(path, a);
  auto r = test::run_sokudo({"verify", path});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("mesh 'mesh' page 2 payload overlaps mesh 'mesh' page 1"), std::string::npos) << r.err;
}

TEST(DamagedArchive, MeshPageOverlappingATableIsListedByVerify) {
  TempDir d;
  const std::string path = make_volume_and_mesh_archive(d);
  if (path.empty()) FAIL() << "tests/data/meshes missing";
  auto a = test::load_archive(path);
  const uint32_t ps = mesh_pages_section(a);
  // The last page (written just before the tables) moved to the payload boundary below the page
  // table and stretched over the table's first records.
  const uint64_t last = a.section(ps).count - 1;
  auto page = a.record<sok::MeshPageRecord>(ps, last);
  const uint64_t table = a.section(ps).offset;
  page.offset = table / sok::kPayloadAlignment * sok::kPayloadAlignment;
  page.stored_size = uint32_t(table + 64 - page.offset);
  ASSERT_LE(table + 64, a.header().toc_offset);
  a.set_record(ps, last, page);
  a.rehash();
  test::save_archive(path, a);
  auto r = test::run_sokudo({"verify", path});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("overlaps"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("table section"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("mesh 'mesh' page " + std::to_string(last)), std::string::npos) << r.err;
}

TEST(DamagedArchive, ZstdFramesThatLieAboutTheirSizeAreRefused) {
  // A real frame of one brick, then its header rewritten to claim other sizes.
  std::vector<unsigned char> brick(sok::kBrickVoxels, 7);
  brick[100] = 1;
  std::vector<unsigned char> frame(ZSTD_compressBound(brick.size()));
  frame.resize(ZSTD_compress(frame.data(), frame.size(), brick.data(), brick.size(), 1));
  std::vector<unsigned char> out(sok::kBrickVoxels);
  ASSERT_TRUE(decode_payload(sok::Codec::kZstd, frame.data(), frame.size(), out.data(), out.size(), "b").is_ok());
  EXPECT_EQ(out, brick);

  // Frame header with an 8-byte content size field claiming 2^32 bytes (RFC 8878 3.1.1.1).
  const unsigned char huge[] = {0x28, 0xb5, 0x2f, 0xfd, 0xe0 /* FCS 8 bytes, single segment */, 0, 0, 0, 0, 1, 0, 0,
                                0,    0x01, 0,    0};
  Status s = decode_payload(sok::Codec::kZstd, huge, sizeof huge, out.data(), out.size(), "brick 3");
  EXPECT_EQ(s.code(), ErrorCode::kFormat);
  EXPECT_NE(s.message().find("declares 4294967296 bytes"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("brick 3"), std::string::npos) << s.message();

  // Unknown content size, truncation, trailing bytes, garbage, nothing.
  std::vector<unsigned char> nosize(ZSTD_compressBound(brick.size()));
  {
    ZSTD_CCtx* c = ZSTD_createCCtx();
    ZSTD_CCtx_setParameter(c, ZSTD_c_contentSizeFlag, 0);
    nosize.resize(ZSTD_compress2(c, nosize.data(), nosize.size(), brick.data(), brick.size()));
    ZSTD_freeCCtx(c);
  }
  EXPECT_EQ(decode_payload(sok::Codec::kZstd, nosize.data(), nosize.size(), out.data(), out.size(), "b").code(),
            ErrorCode::kFormat);
  for (size_t cut = 1; cut < frame.size(); cut += 1 + cut / 3) {
    EXPECT_EQ(decode_payload(sok::Codec::kZstd, frame.data(), cut, out.data(), out.size(), "b").code(),
              ErrorCode::kFormat)
        << "cut at " << cut;
  }
  auto trailing = frame;
  trailing.push_back(0);
  EXPECT_EQ(decode_payload(sok::Codec::kZstd, trailing.data(), trailing.size(), out.data(), out.size(), "b").code(),
            ErrorCode::kFormat);
  const unsigned char garbage[] = {1, 2, 3, 4, 5, 6, 7, 8};
  EXPECT_EQ(decode_payload(sok::Codec::kZstd, garbage, sizeof garbage, out.data(), out.size(), "b").code(),
            ErrorCode::kFormat);
  EXPECT_EQ(decode_payload(sok::Codec::kZstd, garbage, 0, out.data(), out.size(), "b").code(), ErrorCode::kFormat);
  // A raw payload of the wrong size, and an unknown codec.
  EXPECT_EQ(decode_payload(sok::Codec::kNone, brick.data(), brick.size() - 1, out.data(), out.size(), "b").code(),
            ErrorCode::kFormat);
  EXPECT_EQ(decode_payload(sok::Codec(9), brick.data(), brick.size(), out.data(), out.size(), "b").code(),
            ErrorCode::kUnsupported);
}

TEST(DamagedArchive, HugeZstdClaimInsideAnArchiveFailsThatBrickOnly) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  auto a = test::load_archive(path);
  const auto [sec, index] = first_stored(a);
  auto e = a.brick(sec, index);
  ASSERT_EQ(e.codec, uint8_t(sok::Codec::kZstd));
  // Rewrite the frame's content size to 2^32 (frame header descriptor: 8-byte FCS).
  const unsigned char huge[] = {0x28, 0xb5, 0x2f, 0xfd, 0xe0, 0, 0, 0, 0, 1, 0, 0, 0, 0x01, 0, 0};
  ASSERT_GE(e.stored_size, sizeof huge);
  std::memcpy(a.bytes.data() + e.offset, huge, sizeof huge);
  e.stored_size = sizeof huge;
  e.checksum = checksum64(huge, sizeof huge);
  a.set_brick(sec, index, e);
  a.rehash();
  test::save_archive(path, a);
  auto r = test::run_sokudo({"verify", path});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("declares 4294967296 bytes"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1 problem(s)"), std::string::npos) << r.err;
}

TEST(DamagedArchive, TruncationAtManyOffsetsIsRefusedOnOpen) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  const auto full = test::read_file(path);
  const auto a = test::load_archive(path);
  std::set<uint64_t> cuts = {0, 1, 7, 8, 127, 128, 4095, 4096, full.size() - 1};
  for (uint32_t s = 0; s < a.header().section_count; ++s) {
    cuts.insert(a.section(s).offset);
    cuts.insert(a.section(s).offset + 1);
  }
  for (uint64_t c = 4096; c < full.size(); c += 3001) cuts.insert(c);
  const std::string cut = d.file("cut.sok");
  for (uint64_t n : cuts) {
    if (n >= full.size()) continue;
    test::write_file(cut, full.data(), n);
    auto r = Archive::open(cut);
    ASSERT_FALSE(r.is_ok()) << "truncated to " << n;
    EXPECT_EQ(r.status().code(), ErrorCode::kFormat) << n << ": " << r.status().message();
    EXPECT_NE(r.status().message().find("cut.sok"), std::string::npos);
    auto v = test::run_sokudo({"info", cut});
    EXPECT_EQ(v.exit_code, 2) << "truncated to " << n << ": " << v.err;  // not 86 (a sanitizer finding)
  }
}

TEST(DamagedArchive, WrongVolumeParamsAreRefused) {
  TempDir d;
  const std::string path = make_volume_archive(d);
  const auto good = test::load_archive(path);
  const auto h = good.header();
  // VolumeParams live in ObjectRecord::params of object 0.
  const uint64_t params = h.toc_offset + offsetof(sok::ObjectRecord, params);
  struct Case {
    const char* what;
    size_t field;
    std::vector<unsigned char> bytes;
  };
  const uint64_t zero = 0, absurd = ~uint64_t(0);
  auto b8 = [](uint64_t v) { return std::vector<unsigned char>((unsigned char*)&v, (unsigned char*)&v + 8); };
  const Case cases[] = {
      {"dims zero", offsetof(sok::VolumeParams, dims), b8(zero)},
      {"dims absurd", offsetof(sok::VolumeParams, dims) + 8, b8(absurd)},
      {"unknown stored dtype", offsetof(sok::VolumeParams, stored_dtype), {200}},
      {"unknown source dtype", offsetof(sok::VolumeParams, source_dtype), {0}},
      {"levels zero", offsetof(sok::VolumeParams, levels), {0, 0, 0, 0}},
      {"levels absurd", offsetof(sok::VolumeParams, levels), {0xff, 0xff, 0xff, 0xff}},
      {"time steps absurd", offsetof(sok::VolumeParams, timesteps), {0xff, 0xff, 0xff, 0x7f}},
      {"brick size", offsetof(sok::VolumeParams, brick), {32, 0, 0, 0}},
      {"lod filter", offsetof(sok::VolumeParams, lod_filter), {9}},
  };
  for (const auto& c : cases) {
    auto a = good;
    std::memcpy(a.bytes.data() + params + c.field, c.bytes.data(), c.bytes.size());
    a.rehash();
    test::save_archive(path, a);
    Status s = open_volume_archive(path);
    ASSERT_FALSE(s.is_ok()) << c.what;
    EXPECT_EQ(s.code(), ErrorCode::kFormat) << c.what;
    EXPECT_NE(s.message().find("volume '"), std::string::npos) << c.what << ": " << s.message();
    auto r = test::run_sokudo({"verify", path});
    EXPECT_EQ(r.exit_code, 3) << c.what << ": " << r.err;
  }
}
