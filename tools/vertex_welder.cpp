#include "tools/vertex_welder.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <unordered_map>

namespace sokudo {

namespace {

uint32_t bits_of(float f) {
  if (f == 0.f) f = 0.f;  // -0 == +0
  return std::bit_cast<uint32_t>(f);
}

uint64_t mix(uint64_t h) {
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdull;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ull;
  h ^= h >> 33;
  return h;
}

uint64_t hash3(uint32_t x, uint32_t y, uint32_t z) {
  return mix((uint64_t(x) << 32 | y) ^ mix(z + 0x9e3779b97f4a7c15ull));
}

}  // namespace

uint64_t weld_vertices(const std::vector<float>& pos, uint64_t begin, uint64_t end, double tolerance, uint32_t* remap) {
  const uint64_t n = end - begin;
  // Exact pass: open addressing on the coordinate bits. The table holds representatives only
  // and grows (load <= 1/2) as they come: a closed STL surface has about one representative per
  // six corners, so sizing it for every corner would cost 8 bytes per corner for nothing.
  uint64_t cap = 1 << 12, stored = 0;
  std::vector<uint32_t> table(cap, UINT32_MAX);
  auto slot_of = [&](const float* p) { return hash3(bits_of(p[0]), bits_of(p[1]), bits_of(p[2])) & (cap - 1); };
  uint64_t merged = 0;
  for (uint64_t i = 0; i < n; ++i) {
    const float* p = &pos[(begin + i) * 3];
    const uint32_t bx = bits_of(p[0]), by = bits_of(p[1]), bz = bits_of(p[2]);
    uint64_t h = hash3(bx, by, bz) & (cap - 1);
    for (;;) {
      const uint32_t e = table[h];
      if (e == UINT32_MAX) {
        table[h] = uint32_t(begin + i);
        remap[i] = uint32_t(begin + i);
        if (++stored * 2 > cap) {
          std::vector<uint32_t> old(cap * 2, UINT32_MAX);
          old.swap(table);
          cap *= 2;
          for (uint32_t r : old) {
            if (r == UINT32_MAX) continue;
            uint64_t k = slot_of(&pos[size_t(r) * 3]);
            while (table[k] != UINT32_MAX) k = (k + 1) & (cap - 1);
            table[k] = r;
          }
        }
        break;
      }
      const float* q = &pos[size_t(e) * 3];
      if (bits_of(q[0]) == bx && bits_of(q[1]) == by && bits_of(q[2]) == bz) {
        remap[i] = e;
        ++merged;
        break;
      }
      h = (h + 1) & (cap - 1);
    }
  }
  if (!(tolerance > 0)) return merged;
  table.clear();
  table.shrink_to_fit();

  // Tolerance pass over the exact representatives, in file order.
  auto cell_of = [&](float v) { return int64_t(std::floor(double(v) / tolerance)); };
  auto key = [](int64_t x, int64_t y, int64_t z) {
    return mix(uint64_t(x) * 0x9e3779b97f4a7c15ull ^ mix(uint64_t(y) + 0x632be59bd9b4e019ull) ^ (uint64_t(z) << 1));
  };
  std::unordered_multimap<uint64_t, uint32_t> grid;
  std::vector<uint32_t> root(n, UINT32_MAX);  // for representatives: the root they weld onto
  for (uint64_t i = 0; i < n; ++i) {
    const uint32_t v = uint32_t(begin + i);
    if (remap[i] != v) continue;
    const float* p = &pos[size_t(v) * 3];
    const int64_t cx = cell_of(p[0]), cy = cell_of(p[1]), cz = cell_of(p[2]);
    // The earliest representative within T: every one of the 27 cells is searched (stopping at
    // the first cell with a match would pick by cell order, not file order).
    uint32_t found = UINT32_MAX;
    for (int64_t dz = -1; dz <= 1; ++dz)
      for (int64_t dy = -1; dy <= 1; ++dy)
        for (int64_t dx = -1; dx <= 1; ++dx) {
          auto [a, b] = grid.equal_range(key(cx + dx, cy + dy, cz + dz));
          for (auto it = a; it != b; ++it) {
            const float* q = &pos[size_t(it->second) * 3];
            if (std::fabs(double(q[0]) - p[0]) <= tolerance && std::fabs(double(q[1]) - p[1]) <= tolerance &&
                std::fabs(double(q[2]) - p[2]) <= tolerance && (found == UINT32_MAX || it->second < found)) {
              found = it->second;
            }
          }
        }
    if (found == UINT32_MAX) {
      grid.emplace(key(cx, cy, cz), v);
      root[i] = v;
    } else {
      root[i] = found;
      ++merged;
    }
  }
  for (uint64_t i = 0; i < n; ++i) remap[i] = root[remap[i] - begin];
  return merged;
}

}  // namespace sokudo
