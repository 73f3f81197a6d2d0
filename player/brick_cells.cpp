#include "player/brick_cells.h"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include "shaders/config.h"

namespace sokudo {

namespace {
// Cell c spans interior voxels [8c, 8c + 8); with the voxel either side that is block indices
// [8c, 8c + 10) (interior voxel i sits at block index i + 1).
constexpr int kSpan = SOKUDO_CELL + 2;
static_assert(SOKUDO_APRON == 1, "cell ranges read the one-voxel apron");
}  // namespace

std::vector<uint32_t> brick_cell_ranges(const uint16_t* block) {
  constexpr int X = SOKUDO_SLOT_X, Y = SOKUDO_SLOT_Y, Z = SOKUDO_SLOT_Z;
  constexpr int CX = SOKUDO_CELLS_X, CY = SOKUDO_CELLS_Y, CZ = SOKUDO_CELLS_Z;
  // Separable: along x for every row, then y, then z.
  std::vector<uint16_t> lo_x(size_t(CX) * Y * Z), hi_x(lo_x.size());
  for (int r = 0; r < Y * Z; ++r)
    for (int cx = 0; cx < CX; ++cx) {
      const uint16_t* v = block + size_t(r) * X + cx * SOKUDO_CELL;
      const auto [mn, mx] = std::minmax_element(v, v + kSpan);
      lo_x[size_t(r) * CX + cx] = *mn, hi_x[size_t(r) * CX + cx] = *mx;
    }
  std::vector<uint16_t> lo_y(size_t(CX) * CY * Z), hi_y(lo_y.size());
  for (int z = 0; z < Z; ++z)
    for (int cy = 0; cy < CY; ++cy)
      for (int cx = 0; cx < CX; ++cx) {
        uint16_t mn = 0xffff, mx = 0;
        for (int y = cy * SOKUDO_CELL; y < cy * SOKUDO_CELL + kSpan; ++y) {
          const size_t i = size_t(z * Y + y) * CX + cx;
          mn = std::min(mn, lo_x[i]), mx = std::max(mx, hi_x[i]);
        }
        lo_y[size_t(z * CY + cy) * CX + cx] = mn, hi_y[size_t(z * CY + cy) * CX + cx] = mx;
      }
  std::vector<uint32_t> out(SOKUDO_CELL_RECORD);
  for (int cz = 0; cz < CZ; ++cz)
    for (int cy = 0; cy < CY; ++cy)
      for (int cx = 0; cx < CX; ++cx) {
        uint16_t mn = 0xffff, mx = 0;
        for (int z = cz * SOKUDO_CELL; z < cz * SOKUDO_CELL + kSpan; ++z) {
          const size_t i = size_t(z * CY + cy) * CX + cx;
          mn = std::min(mn, lo_y[i]), mx = std::max(mx, hi_y[i]);
        }
        out[size_t(cx + CX * (cy + CY * cz))] = uint32_t(mn) | uint32_t(mx) << 16;
      }
  uint16_t mn = 0xffff, mx = 0;
  for (int i = 0; i < SOKUDO_CELLS_PER_BRICK; ++i)
    mn = std::min(mn, uint16_t(out[size_t(i)] & 0xffff)), mx = std::max(mx, uint16_t(out[size_t(i)] >> 16));
  out[SOKUDO_CELLS_PER_BRICK] = uint32_t(mn) | uint32_t(mx) << 16;
  return out;
}

bool cell_range_clear(uint32_t range, const CellClearRule& r) {
  // Window units. The shader maps in float (unorm * scale + offset, scale and offset rounded to
  // float): its error grows with their size, so the margin does too (8 ulps of the larger, which
  // a narrow window over a wide range makes large), plus a fixed part far below a LUT entry.
  const double margin = 1e-4 + 8 * double(FLT_EPSILON) * (std::abs(r.scale) + std::abs(r.offset) + 1);
  auto window = [&](uint32_t unorm) { return double(unorm) / 65535.0 * r.scale + r.offset; };
  const double a = window(range & 0xffffu), b = window(range >> 16);
  return std::max(a, b) <= r.below - margin || std::min(a, b) >= r.above + margin;
}

void cell_runs(uint32_t* record, const CellClearRule& r) {
  constexpr int CX = SOKUDO_CELLS_X, CY = SOKUDO_CELLS_Y, CZ = SOKUDO_CELLS_Z, N = SOKUDO_CELLS_PER_BRICK;
  bool clear[N];
  for (int i = 0; i < N; ++i) clear[i] = cell_range_clear(record[i], r);
  uint32_t* runs = record + SOKUDO_CELL_RUNS;
  std::fill_n(runs, N, 0u);
  int8_t k[N];
  for (int o = 0; o < 8; ++o) {
    const int s[3] = {o & 1 ? -1 : 1, o & 2 ? -1 : 1, o & 4 ? -1 : 1};
    // From the octant's far corner, so the 7 neighbours towards it are final when read; a
    // neighbour outside the brick ends the run.
    for (int kz = 0; kz < CZ; ++kz)
      for (int ky = 0; ky < CY; ++ky)
        for (int kx = 0; kx < CX; ++kx) {
          const int x = s[0] > 0 ? CX - 1 - kx : kx, y = s[1] > 0 ? CY - 1 - ky : ky, z = s[2] > 0 ? CZ - 1 - kz : kz;
          const int i = x + CX * (y + CY * z);
          int m = 7;
          for (int n = 1; n < 8 && clear[i]; ++n) {
            const int X = x + (n & 1 ? s[0] : 0), Y = y + (n & 2 ? s[1] : 0), Z = z + (n & 4 ? s[2] : 0);
            const bool in = X >= 0 && Y >= 0 && Z >= 0 && X < CX && Y < CY && Z < CZ;
            m = std::min(m, in ? k[X + CX * (Y + CY * Z)] + 1 : 0);
          }
          k[i] = int8_t(clear[i] ? m : -1);
          if (k[i] > 0) runs[i] |= uint32_t(k[i]) << (3 * o);
        }
  }
}

}  // namespace sokudo
