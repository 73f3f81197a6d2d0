// sokudo serve through the built binary: zarrita (an independent Zarr v3 reader) reads the
// served store over HTTP and gets exactly what it reads from `sokudo export`'s files; under load
// (tests/scripts/serve_load.py: 8 clients, random keys and byte ranges) every response equals the
// exported bytes, memory stays flat, paths that try to leave the store get 404, and SIGTERM stops
// the server cleanly.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "tests/support/test_support.h"

namespace test = sokudo::test;
using test::TempDir;

namespace {

std::string q(const std::string& s) { return test::shell_quote(s); }

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAsan = true;  // built with -fsanitize=address (SOKUDO_SANITIZE)
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAsan = true;
#else
constexpr bool kAsan = false;
#endif
#else
constexpr bool kAsan = false;
#endif

void convert(const std::string& data, const std::vector<std::string>& flags, const std::string& sok) {
  const std::string in = test::test_data(data);
  ASSERT_FALSE(in.empty()) << data;
  std::vector<std::string> args = {"volume", in, "-o", sok, "-q"};
  args.insert(args.end(), flags.begin(), flags.end());
  auto r = test::run_sokudo(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

TEST(ZarrServe, ZarritaReadsTheServedStoreExactlyAsTheExport) {
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"volumes/ch2better.nii.gz", {"--store", "u16", "--window", "0:200", "--empty-below", "5"}},
      {"volumes4d/example4d.nii.gz", {}},
  };
  for (const auto& [data, flags] : cases) {
    SCOPED_TRACE(data);
    TempDir d;
    convert(data, flags, d.file("a.sok"));
    ASSERT_EQ(test::run_sokudo({"export", d.file("a.sok"), "-o", d.file("a.ome.zarr"), "-q"}).exit_code, 0);
    const std::string dump = q(test::test_scripts_dir() + "/../js/zarr_dump.mjs");
    // Start the server on a free port, read it over HTTP, stop it with SIGTERM.
    const std::string script = q(test::sokudo_bin()) + " serve " + q(d.file("a.sok")) + " --port 0 > " +
                               q(d.file("serve.log")) + " & pid=$!; for i in $(seq 100); do grep -q http " +
                               q(d.file("serve.log")) + " && break; sleep 0.05; done; url=$(grep -o 'http://[^ ]*' " +
                               q(d.file("serve.log")) + "); node " + dump + " \"$url\" " + q(d.file("http")) +
                               " && node " + dump + " " + q(d.file("a.ome.zarr")) + " " + q(d.file("dir")) +
                               "; rc=$?; kill -TERM $pid; wait $pid; echo \"serve exit $?\"; exit $rc";
    auto r = test::run_command(script);
    ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
    EXPECT_NE(r.out.find("serve exit 0"), std::string::npos) << r.out;
    for (const auto& f : test::list_dir(d.file("dir"))) {
      if (f == "meta.json") continue;
      EXPECT_TRUE(test::read_file(d.file("http/" + f)) == test::read_file(d.file("dir/" + f))) << f;
    }
    EXPECT_FALSE(test::list_dir(d.file("dir")).empty());
  }
}

TEST(ZarrServe, UnderLoadEveryResponseEqualsTheExport) {
  TempDir d;
  convert("volumes/ch2better.nii.gz", {"--store", "u16", "--window", "0:200", "--empty-below", "5"}, d.file("a.sok"));
  ASSERT_EQ(test::run_sokudo({"export", d.file("a.sok"), "-o", d.file("a.ome.zarr"), "-q"}).exit_code, 0);
  // ASan keeps freed memory in quarantine (256 MiB by default), which serve_load's flat-memory
  // check would take for growth; a small quarantine keeps the check meaningful there too.
  if (kAsan) {
    const char* asan = std::getenv("ASAN_OPTIONS");
    setenv("ASAN_OPTIONS", (std::string(asan ? asan : "") + ":quarantine_size_mb=8").c_str(), 1);
  }
  auto r = test::run_python(
      "serve_load.py", {test::sokudo_bin(), d.file("a.sok"), d.file("a.ome.zarr"), "--seconds", "4", "--clients", "8"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("serve_load: OK"), std::string::npos) << r.out;
}

TEST(ZarrServe, RefusesWhatItCannotServe) {
  TempDir d;
  auto missing = test::run_sokudo({"serve", d.file("nope.sok"), "--port", "0"});
  EXPECT_EQ(missing.exit_code, 2) << missing.err;
  convert("volumes/itk_KmeansTest_T1.nii.gz", {}, d.file("a.sok"));
  auto bind = test::run_sokudo({"serve", d.file("a.sok"), "--bind", "localhost.example", "--port", "0"});
  EXPECT_EQ(bind.exit_code, 1) << bind.err;
  EXPECT_NE(bind.err.find("--bind"), std::string::npos) << bind.err;
}

}  // namespace
