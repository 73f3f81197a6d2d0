// Helpers shared by the test suites: temporary directories, running the CLI, the Python
// reference scripts, and reading environment paths.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

namespace sokudo::test {

// A fresh directory under $TMPDIR, removed with its contents at destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

struct RunResult {
  int exit_code = -1;
  std::string out, err;  // stdout, stderr
};

// Runs a shell command line; captures stdout and stderr.
RunResult run_command(const std::string& command_line);
// Runs the sokudo CLI ($SOKUDO_BIN) with the given arguments (shell-quoted here).
RunResult run_sokudo(const std::vector<std::string>& args);
// Runs tests/scripts/<script> with Debian's python3 ($SOKUDO_PYTHON).
RunResult run_python(const std::string& script, const std::vector<std::string>& args);
// Prints "[figure] Suite.Test: TEXT" (first line) on stdout: the figure a reference check measured,
// which scripts/bench collects from `ctest -V` into docs/targets.md ("Geometry and shading").
void report_figure(const std::string& text);
// A gtest parameter name from any text: every character but letters and digits becomes '_'.
std::string param_name(std::string text);
// Writes an HDF5 file with h5py (tests/scripts/write_hdf5_volume.py OUT ARGS...).
::testing::AssertionResult write_hdf5(const std::string& out, std::vector<std::string> args);
std::string shell_quote(const std::string& s);

// $SOKUDO_TEST_DATA/<relative> (tests/data, the real third-party files that travel with the
// repository), or "" when the file is missing: callers fail the test, never skip it.
std::string test_data(const std::string& relative);
std::string env_or(const char* name, const std::string& fallback);
// The sokudo binary under test.
std::string sokudo_bin();
// tests/scripts in the source tree ($SOKUDO_TEST_SCRIPTS); its parent holds tests/fuzz.
std::string test_scripts_dir();

std::vector<unsigned char> read_file(const std::string& path);
void write_file(const std::string& path, const void* data, size_t size);
bool file_exists(const std::string& path);
// Names in a directory (no . and ..).
std::vector<std::string> list_dir(const std::string& path);

}  // namespace sokudo::test
