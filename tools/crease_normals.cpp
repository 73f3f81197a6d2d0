#include "tools/crease_normals.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <array>
#include <cmath>
#include <cstring>

namespace sokudo {

namespace {

using Vec = std::array<float, 3>;

// Vertex -> its corners (triangle * 3 + k), compressed rows.
struct Corners {
  std::vector<uint32_t> offset;  // nv + 1
  std::vector<uint32_t> corner;
};

Corners vertex_corners(const std::vector<uint32_t>& tri, size_t nv) {
  Corners c;
  c.offset.assign(nv + 1, 0);
  for (uint32_t v : tri) ++c.offset[size_t(v) + 1];
  for (size_t v = 0; v < nv; ++v) c.offset[v + 1] += c.offset[v];
  c.corner.resize(tri.size());
  std::vector<uint32_t> next(c.offset.begin(), c.offset.end() - 1);
  for (size_t i = 0; i < tri.size(); ++i) c.corner[next[tri[i]]++] = uint32_t(i);
  return c;
}

// Per triangle: its area-weighted normal (the edge cross product) and that normal's direction.
void face_normals(const std::vector<float>& pos, const std::vector<uint32_t>& tri, std::vector<Vec>& area,
                  std::vector<Vec>& unit) {
  const size_t nt = tri.size() / 3;
  area.resize(nt), unit.resize(nt);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nt, 1 << 14), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t t = r.begin(); t < r.end(); ++t) {
      const float* a = &pos[size_t(tri[t * 3]) * 3];
      const float* b = &pos[size_t(tri[t * 3 + 1]) * 3];
      const float* c = &pos[size_t(tri[t * 3 + 2]) * 3];
      const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
      const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
      const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
      const double l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      for (int q = 0; q < 3; ++q) {
        area[t][q] = float(n[q]);
        unit[t][q] = l > 0 && std::isfinite(l) ? float(n[q] / l) : 0.f;
      }
    }
  });
}

// The normal of every corner of vertex v, in the order of its corner list: the area-weighted sum of
// the faces at v within the crease of the corner's own face (summed in one order for every corner,
// so corners that see the same faces get bit-identical normals).
void corner_normals(const Corners& c, size_t v, const std::vector<Vec>& area, const std::vector<Vec>& unit,
                    float cos_limit, std::vector<Vec>& out) {
  const uint32_t b = c.offset[v], e = c.offset[v + 1];
  out.resize(e - b);
  for (uint32_t i = b; i < e; ++i) {
    const uint32_t ti = c.corner[i] / 3;
    double s[3] = {0, 0, 0};
    for (uint32_t j = b; j < e; ++j) {
      const uint32_t tj = c.corner[j] / 3;
      const Vec& ui = unit[ti];
      const Vec& uj = unit[tj];
      if (tj != ti && ui[0] * uj[0] + ui[1] * uj[1] + ui[2] * uj[2] < cos_limit) continue;
      for (int q = 0; q < 3; ++q) s[q] += area[tj][q];
    }
    const double l = std::sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
    for (int q = 0; q < 3; ++q) out[i - b][q] = l > 0 && std::isfinite(l) ? float(s[q] / l) : (q == 2 ? 1.f : 0.f);
  }
}

// Distinct normals of `n` in first-seen order; group[i] = the index of n[i]'s.
size_t distinct(const std::vector<Vec>& n, std::vector<Vec>& reps, std::vector<uint32_t>& group) {
  reps.clear();
  group.resize(n.size());
  for (size_t i = 0; i < n.size(); ++i) {
    size_t k = 0;
    while (k < reps.size() && std::memcmp(reps[k].data(), n[i].data(), sizeof(Vec)) != 0) ++k;
    if (k == reps.size()) reps.push_back(n[i]);
    group[i] = uint32_t(k);
  }
  return reps.size();
}

}  // namespace

CreaseStats crease_normals(std::vector<float>& positions, std::vector<float>& normals, std::vector<uint32_t>& triangles,
                           double crease_degrees, const std::vector<bool>& fixed) {
  const size_t nv = positions.size() / 3;
  const float cos_limit = crease_degrees >= 180 ? -2.f : float(std::cos(crease_degrees * 3.14159265358979323846 / 180));
  const Corners c = vertex_corners(triangles, nv);
  std::vector<Vec> area, unit;
  face_normals(positions, triangles, area, unit);
  // Runs f(v, groups, reps, group) for every vertex that may split, on the pool.
  auto each_vertex = [&](auto&& f) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 1 << 12), [&](const tbb::blocked_range<size_t>& r) {
      std::vector<Vec> n, reps;
      std::vector<uint32_t> group;
      for (size_t v = r.begin(); v < r.end(); ++v) {
        if ((!fixed.empty() && fixed[v]) || c.offset[v + 1] == c.offset[v]) continue;
        corner_normals(c, v, area, unit, cos_limit, n);
        f(v, distinct(n, reps, group), reps, group);
      }
    });
  };
  // Pass 1: how many vertices each vertex becomes; then where its new ones go.
  std::vector<uint32_t> extra(nv + 1, 0);
  each_vertex([&](size_t v, size_t k, const std::vector<Vec>&, const std::vector<uint32_t>&) {
    extra[v + 1] = uint32_t(k - 1);
  });
  for (size_t v = 0; v < nv; ++v) extra[v + 1] += extra[v];
  CreaseStats st;
  st.split = extra[nv];
  positions.resize((nv + st.split) * 3);
  normals.resize((nv + st.split) * 3, 0.f);
  // Pass 2: the normals, the new vertices' positions and the corners' vertex numbers.
  each_vertex([&](size_t v, size_t k, const std::vector<Vec>& reps, const std::vector<uint32_t>& group) {
    auto id_of = [&](size_t g) { return g == 0 ? v : nv + extra[v] + g - 1; };
    for (size_t g = 0; g < k; ++g) {
      std::memcpy(&normals[id_of(g) * 3], reps[g].data(), sizeof(Vec));
      if (g) std::memcpy(&positions[id_of(g) * 3], &positions[v * 3], sizeof(Vec));
    }
    for (uint32_t i = c.offset[v]; i < c.offset[v + 1]; ++i)
      triangles[c.corner[i]] = uint32_t(id_of(group[i - c.offset[v]]));
  });
  return st;
}

}  // namespace sokudo
