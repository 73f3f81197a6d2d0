#include "formats/io/hdf5_util.h"

namespace sokudo {

bool link_path_exists(hid_t file, const std::string& path) {
  // H5Lexists fails (rather than answering false) when an intermediate group is missing, so
  // check each component in turn.
  for (size_t pos = 1;;) {
    const size_t next = path.find('/', pos);
    const std::string prefix = path.substr(0, next);
    if (prefix.size() > 1 && H5Lexists(file, prefix.c_str(), H5P_DEFAULT) <= 0) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
    if (next == std::string::npos) return true;
    pos = next + 1;
  }
}

bool is_dataset_at(hid_t file, const std::string& path) {
  if (!link_path_exists(file, path)) return false;
  H5O_info_t info{};
  if (H5Oget_info_by_name2(file, path.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) {
    H5Eclear2(H5E_DEFAULT);
    return false;
  }
  return info.type == H5O_TYPE_DATASET;
}

}  // namespace sokudo
