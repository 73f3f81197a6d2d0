// Crash-safe publishing of output files: write under a temporary name in the destination's
// directory, then publish_file() fsyncs it, renames it onto the destination and fsyncs the
// directory. Used by ArchiveWriter and by every extract writer.
#pragma once

#include <string>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

// "<dir>/.<name>.tmp.<pid>.<random><keep_suffix>" beside `destination`; keep_suffix lets libraries
// that dispatch on the extension (".nii.gz") see the right one.
std::string temporary_name_for(const std::string& destination, const std::string& keep_suffix = "");
// The prefix all temporaries of `destination` share (for stale-file cleanup).
std::string temporary_prefix_for(const std::string& destination);
std::string directory_of(const std::string& path);
// Paths of the temporaries beside `destination` whose creating process no longer runs (a killed
// writer's leftovers), for the next writer to remove or recover.
std::vector<std::string> stale_temporaries(const std::string& destination);

// An unlinked read-write file beside `destination` (O_TMPFILE, or created and unlinked at once)
// for data a writer needs until it publishes: it vanishes with the process whatever happens.
// `what` names it in the error ("the payload spool").
Result<int> open_scratch_file(const std::string& destination, const std::string& what);

// fsync(temp), rename(temp, destination), fsync(directory). On failure the temporary is removed.
Status publish_file(const std::string& temp, const std::string& destination);

// Owns a temporary path and removes it unless released.
class TemporaryFile {
 public:
  explicit TemporaryFile(std::string path) : path_(std::move(path)) {}
  ~TemporaryFile();
  TemporaryFile(const TemporaryFile&) = delete;
  TemporaryFile& operator=(const TemporaryFile&) = delete;
  const std::string& path() const { return path_; }
  // publish_file() onto destination; the temporary is gone afterwards either way.
  Status publish(const std::string& destination);

 private:
  std::string path_;
};

}  // namespace sokudo
