// A mesh vertex as its position and normal bits (six floats, compared bytewise): the key that
// merges the vertices meshlets repeat (tools/mesh_extract.cpp) and welds a cell's corners by
// position and normal (tools/mesh_out_of_core.cpp).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace sokudo {

struct VertexKey {
  float v[6];  // x y z nx ny nz
  bool operator==(const VertexKey& o) const { return std::memcmp(v, o.v, sizeof v) == 0; }
};

struct VertexKeyHash {  // FNV-1a over the six words
  size_t operator()(const VertexKey& k) const {
    uint64_t h = 1469598103934665603ull;
    uint32_t w[6];
    std::memcpy(w, k.v, sizeof w);
    for (uint32_t x : w) h = (h ^ x) * 1099511628211ull;
    return size_t(h ^ (h >> 29));
  }
};

}  // namespace sokudo
