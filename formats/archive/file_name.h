// File-name helpers shared by the readers, the writers and the CLI.
#pragma once

#include <string>

namespace sokudo {

// The file name of `path` without its directory and extension, as an object name: the
// compound extensions of compressed inputs (.nii.gz, .ply.gz, .obj.gz, .stl.gz) come off whole,
// at most 63 bytes (the archive's name field), `fallback` when nothing is left.
std::string file_stem(const std::string& path, const std::string& fallback);

}  // namespace sokudo
