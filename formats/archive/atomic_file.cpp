#include "formats/archive/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <random>

namespace sokudo {

std::string directory_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

Result<int> open_scratch_file(const std::string& destination, const std::string& what) {
  int fd = ::open(directory_of(destination).c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd >= 0) return fd;
  std::string name = temporary_name_for(destination, ".scratch");
  fd = ::open(name.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) return error(ErrorCode::kIo, name + ": cannot create " + what + ": " + std::strerror(errno));
  ::unlink(name.c_str());
  return fd;
}

std::string temporary_prefix_for(const std::string& destination) {
  const auto slash = destination.find_last_of('/');
  const std::string base = slash == std::string::npos ? destination : destination.substr(slash + 1);
  return "." + base + ".tmp.";
}

std::string temporary_name_for(const std::string& destination, const std::string& keep_suffix) {
  static thread_local std::mt19937 rng{std::random_device{}()};
  char suffix[40];
  std::snprintf(suffix, sizeof suffix, "%ld.%08x", long(getpid()), unsigned(rng()));
  return directory_of(destination) + "/" + temporary_prefix_for(destination) + suffix + keep_suffix;
}

std::vector<std::string> stale_temporaries(const std::string& destination) {
  const std::string dir = directory_of(destination);
  const std::string prefix = temporary_prefix_for(destination);
  std::vector<std::string> out;
  DIR* d = opendir(dir.c_str());
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    const std::string name = e->d_name;
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
    if (pid <= 0) continue;
    if (kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;  // owner alive (or not ours to judge)
    out.push_back(dir + "/" + name);
  }
  closedir(d);
  return out;
}

Status publish_file(const std::string& temp, const std::string& destination) {
  auto fail = [&](const std::string& what) {
    const int err = errno;
    ::unlink(temp.c_str());
    return error(ErrorCode::kIo, destination + ": " + what + ": " + std::strerror(err) + "; nothing published");
  };
  const int fd = ::open(temp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return fail("cannot reopen temporary file " + temp);
  const int r = ::fsync(fd);
  ::close(fd);
  if (r != 0) return fail("fsync failed");
  if (::rename(temp.c_str(), destination.c_str()) != 0) return fail("rename failed");
  const int dfd = ::open(directory_of(destination).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status::ok();
}

TemporaryFile::~TemporaryFile() {
  if (!path_.empty()) ::unlink(path_.c_str());
}

Status TemporaryFile::publish(const std::string& destination) {
  const std::string p = path_;
  path_.clear();
  return publish_file(p, destination);
}

}  // namespace sokudo
