#include "tests/support/test_support.h"

#include <dirent.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace sokudo::test {

TempDir::TempDir() {
  std::string tmpl = env_or("TMPDIR", "/tmp") + "/sokudo-test-XXXXXX";
  if (!mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
  path_ = tmpl;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

static std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

RunResult run_command(const std::string& cmd) {
  TempDir d;
  const std::string out = d.file("out"), err = d.file("err");
  const std::string full = "(" + cmd + ") >" + out + " 2>" + err + " </dev/null";
  const int st = std::system(full.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

std::string sokudo_bin() { return env_or("SOKUDO_BIN", SOKUDO_DEFAULT_BIN); }

std::string test_scripts_dir() { return env_or("SOKUDO_TEST_SCRIPTS", SOKUDO_DEFAULT_TEST_SCRIPTS); }

RunResult run_sokudo(const std::vector<std::string>& args) {
  std::string cmd = shell_quote(sokudo_bin());
  for (const auto& a : args) cmd += " " + shell_quote(a);
  return run_command(cmd);
}

RunResult run_python(const std::string& script, const std::vector<std::string>& args) {
  std::string cmd = shell_quote(env_or("SOKUDO_PYTHON", SOKUDO_DEFAULT_PYTHON)) + " " +
                    shell_quote(env_or("SOKUDO_TEST_SCRIPTS", SOKUDO_DEFAULT_TEST_SCRIPTS) + "/" + script);
  for (const auto& a : args) cmd += " " + shell_quote(a);
  return run_command(cmd);
}

std::string param_name(std::string text) {
  for (auto& c : text)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return text;
}

void report_figure(const std::string& text) {
  if (text.empty()) return;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "(no test)";
  std::printf("[figure] %s: %s\n", name.c_str(), text.substr(0, text.find('\n')).c_str());
  std::fflush(stdout);
}

::testing::AssertionResult write_hdf5(const std::string& out, std::vector<std::string> args) {
  args.insert(args.begin(), out);
  auto r = run_python("write_hdf5_volume.py", args);
  if (r.exit_code != 0) return ::testing::AssertionFailure() << "write_hdf5_volume.py failed: " << r.err;
  return ::testing::AssertionSuccess();
}

std::string test_data(const std::string& relative) {
  const std::string root = env_or("SOKUDO_TEST_DATA", SOKUDO_DEFAULT_TEST_DATA);
  if (root.empty()) return "";
  const std::string p = root + "/" + relative;
  return file_exists(p) ? p : "";
}

std::vector<unsigned char> read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

void write_file(const std::string& path, const void* data, size_t size) {
  std::ofstream f(path, std::ios::binary);
  f.write(static_cast<const char*>(data), std::streamsize(size));
}

bool file_exists(const std::string& path) {
  struct stat st {};
  return stat(path.c_str(), &st) == 0;
}

std::vector<std::string> list_dir(const std::string& path) {
  std::vector<std::string> names;
  if (DIR* d = opendir(path.c_str())) {
    while (dirent* e = readdir(d)) {
      const std::string n = e->d_name;
      if (n != "." && n != "..") names.push_back(n);
    }
    closedir(d);
  }
  return names;
}

}  // namespace sokudo::test
