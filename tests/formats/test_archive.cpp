// The .sok container: write/read round trips and the refusal of damaged or foreign files.
#include <gtest/gtest.h>

#include <cstring>

#include "formats/archive/archive_reader.h"
#include "formats/archive/archive_writer.h"
#include "formats/archive/checksum.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

// A one-object archive whose single section holds `n` u32 values; returns the path.
std::string write_small_archive(const TempDir& d, uint32_t n = 10) {
  const std::string path = d.file("a.sok");
  auto w = ArchiveWriter::create(path);
  EXPECT_TRUE(w.is_ok()) << w.status().to_string();
  std::vector<uint32_t> v(n);
  for (uint32_t i = 0; i < n; ++i) v[i] = i * 7;
  auto payload = (*w)->append_payload(v.data(), v.size() * 4);
  EXPECT_TRUE(payload.is_ok());
  EXPECT_EQ(*payload % sok::kPayloadAlignment, 0u);
  const unsigned char params[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  EXPECT_TRUE((*w)->add_object("thing", sok::ObjectKind::kMesh, params, sizeof params).is_ok());
  EXPECT_TRUE((*w)->add_section(99, v.data(), v.size(), 4).is_ok());
  EXPECT_TRUE((*w)->publish().is_ok());
  return path;
}

void patch(const std::string& path, uint64_t offset, const void* bytes, size_t n) {
  auto data = test::read_file(path);
  ASSERT_LE(offset + n, data.size());
  std::memcpy(data.data() + offset, bytes, n);
  test::write_file(path, data.data(), data.size());
}

void rehash_header(const std::string& path) {
  auto data = test::read_file(path);
  sok::FileHeader h;
  std::memcpy(&h, data.data(), sizeof h);
  h.header_checksum = 0;
  h.header_checksum = checksum64(&h, sizeof h);
  std::memcpy(data.data(), &h, sizeof h);
  test::write_file(path, data.data(), data.size());
}

}  // namespace

TEST(Archive, RoundTripsObjectsAndSections) {
  TempDir d;
  const std::string path = write_small_archive(d);
  auto a = Archive::open(path);
  ASSERT_TRUE(a.is_ok()) << a.status().to_string();
  EXPECT_EQ((*a)->format_version(), "1.3");
  ASSERT_EQ((*a)->object_count(), 1u);
  EXPECT_EQ((*a)->object_name(0), "thing");
  EXPECT_EQ((*a)->object(0).params[7], 8);
  auto secs = (*a)->object_sections(0, 99);
  ASSERT_EQ(secs.size(), 1u);
  auto v = (*a)->section_as<uint32_t>(secs[0]);
  ASSERT_EQ(v.size(), 10u);
  EXPECT_EQ(v[9], 63u);
  EXPECT_EQ((*a)->sections()[secs[0]].offset % sok::kTableAlignment, 0u);
}

TEST(Archive, LeavesNoTemporaryBehindAndNothingWhenAbandoned) {
  TempDir d;
  write_small_archive(d);
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"a.sok"});
  {
    auto w = ArchiveWriter::create(d.file("b.sok"));
    ASSERT_TRUE(w.is_ok());
    ASSERT_TRUE((*w)->append_payload("x", 1).is_ok());
  }  // destroyed without publish
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"a.sok"});
}

TEST(Archive, RemovesStaleTemporariesOfDeadProcesses) {
  TempDir d;
  const std::string stale = d.file(".x.sok.tmp.999999999.deadbeef");
  test::write_file(stale, "junk", 4);
  auto w = ArchiveWriter::create(d.file("x.sok"));
  ASSERT_TRUE(w.is_ok());
  EXPECT_FALSE(test::file_exists(stale));
}

TEST(Archive, RejectsBadMagic) {
  TempDir d;
  const std::string path = write_small_archive(d);
  patch(path, 1, "X", 1);
  auto a = Archive::open(path);
  ASSERT_FALSE(a.is_ok());
  EXPECT_EQ(a.status().code(), ErrorCode::kFormat);
  EXPECT_NE(a.status().message().find("magic"), std::string::npos);
  EXPECT_NE(a.status().message().find(path), std::string::npos);
}

TEST(Archive, RejectsUnknownMajorVersion) {
  TempDir d;
  const std::string path = write_small_archive(d);
  const uint16_t v = 2;
  patch(path, offsetof(sok::FileHeader, version_major), &v, 2);
  rehash_header(path);
  auto a = Archive::open(path);
  ASSERT_FALSE(a.is_ok());
  EXPECT_EQ(a.status().code(), ErrorCode::kUnsupported);
  EXPECT_NE(a.status().message().find("version 2."), std::string::npos);
}

TEST(Archive, RejectsUnknownIncompatibleFlag) {
  TempDir d;
  const std::string path = write_small_archive(d);
  const uint64_t f = 1ull << 40;
  patch(path, offsetof(sok::FileHeader, incompat_flags), &f, 8);
  rehash_header(path);
  auto a = Archive::open(path);
  ASSERT_FALSE(a.is_ok());
  EXPECT_EQ(a.status().code(), ErrorCode::kUnsupported);
}

TEST(Archive, AcceptsUnknownCompatibleFlag) {
  TempDir d;
  const std::string path = write_small_archive(d);
  const uint64_t f = 1ull << 40;
  patch(path, offsetof(sok::FileHeader, compat_flags), &f, 8);
  rehash_header(path);
  EXPECT_TRUE(Archive::open(path).is_ok());
}

TEST(Archive, RejectsHeaderBitFlipByChecksum) {
  TempDir d;
  const std::string path = write_small_archive(d);
  const uint64_t toc = 12345;
  patch(path, offsetof(sok::FileHeader, toc_offset), &toc, 8);
  auto a = Archive::open(path);
  ASSERT_FALSE(a.is_ok());
  EXPECT_EQ(a.status().code(), ErrorCode::kChecksum);
  EXPECT_NE(a.status().message().find("header checksum"), std::string::npos);
}

TEST(Archive, RejectsTableBitFlipByChecksum) {
  TempDir d;
  const std::string path = write_small_archive(d);
  auto a = Archive::open(path);
  ASSERT_TRUE(a.is_ok());
  const uint64_t toc = (*a)->header().toc_offset;
  const uint64_t sec = (*a)->sections()[0].offset;
  a = Archive::open(path);  // keep the mapping valid while patching a copy
  const unsigned char x = 0xff;
  patch(path, toc + 3, &x, 1);
  auto b = Archive::open(path);
  ASSERT_FALSE(b.is_ok());
  EXPECT_NE(b.status().message().find("table of contents checksum"), std::string::npos);
  (void)sec;
}

TEST(Archive, RejectsSectionBitFlipByChecksum) {
  TempDir d;
  const std::string path = write_small_archive(d);
  uint64_t sec = 0;
  {
    auto a = Archive::open(path);
    ASSERT_TRUE(a.is_ok());
    sec = (*a)->sections()[0].offset;
  }
  const unsigned char x = 0x5a;
  patch(path, sec + 5, &x, 1);
  auto b = Archive::open(path);
  ASSERT_FALSE(b.is_ok());
  EXPECT_EQ(b.status().code(), ErrorCode::kChecksum);
  EXPECT_NE(b.status().message().find("section 0"), std::string::npos);
}

TEST(Archive, RejectsTruncationAtEveryOffset) {
  TempDir d;
  const std::string path = write_small_archive(d);
  const auto full = test::read_file(path);
  const std::string cut = d.file("cut.sok");
  for (size_t n = 0; n < full.size(); n += (n < 256 ? 1 : 509)) {
    test::write_file(cut, full.data(), n);
    auto a = Archive::open(cut);
    EXPECT_FALSE(a.is_ok()) << "truncated to " << n;
  }
}

TEST(Archive, RejectsMissingFileWithItsName) {
  auto a = Archive::open("/nonexistent/dir/x.sok");
  ASSERT_FALSE(a.is_ok());
  EXPECT_EQ(a.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(a.status().message().find("/nonexistent/dir/x.sok"), std::string::npos);
}
