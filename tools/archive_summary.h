// The summary of an archive that `sokudo info` prints: one JSON document per archive, also the
// source of the text form. Each object kind contributes its own fields.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "formats/archive/archive_reader.h"

namespace sokudo {

Result<nlohmann::ordered_json> summarize_archive(const Archive& archive);
Result<nlohmann::ordered_json> summarize_volume(const Archive& archive, size_t object);
// Mesh objects (tools/mesh_summary.cpp).
Result<nlohmann::ordered_json> summarize_mesh(const Archive& archive, size_t object);
std::string describe_archive(const nlohmann::ordered_json& summary);

}  // namespace sokudo
