#include "formats/io/polygon_triangulator.h"

#include <cmath>

namespace sokudo {

namespace {

struct P2 {
  double x, y;
};

double cross(const P2& a, const P2& b, const P2& c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }

bool same(const P2& a, const P2& b) { return a.x == b.x && a.y == b.y; }

// p inside or on the boundary of counter-clockwise triangle abc.
bool in_triangle(const P2& a, const P2& b, const P2& c, const P2& p) {
  return cross(a, b, p) >= 0 && cross(b, c, p) >= 0 && cross(c, a, p) >= 0;
}

}  // namespace

void triangulate_polygon(std::span<const uint32_t> corners, const float* pos, std::vector<uint32_t>& out) {
  const size_t n = corners.size();
  if (n < 3) return;
  if (n == 3) {
    out.insert(out.end(), corners.begin(), corners.end());
    return;
  }
  // Newell normal: robust for non-planar and concave polygons.
  double nx = 0, ny = 0, nz = 0;
  for (size_t i = 0; i < n; ++i) {
    const float* a = pos + size_t(corners[i]) * 3;
    const float* b = pos + size_t(corners[(i + 1) % n]) * 3;
    nx += (double(a[1]) - b[1]) * (double(a[2]) + b[2]);
    ny += (double(a[2]) - b[2]) * (double(a[0]) + b[0]);
    nz += (double(a[0]) - b[0]) * (double(a[1]) + b[1]);
  }
  // Project on the plane orthogonal to the dominant axis, oriented so the polygon is CCW.
  int ax = 0, ay = 1;
  bool flip = false;
  const double anx = std::fabs(nx), any = std::fabs(ny), anz = std::fabs(nz);
  if (anx >= any && anx >= anz) {
    ax = 1;
    ay = 2;
    flip = nx < 0;
  } else if (any >= anz) {
    ax = 2;
    ay = 0;
    flip = ny < 0;
  } else {
    ax = 0;
    ay = 1;
    flip = nz < 0;
  }
  std::vector<P2> p(n);
  for (size_t i = 0; i < n; ++i) {
    const float* v = pos + size_t(corners[i]) * 3;
    p[i] = {double(v[ax]), flip ? -double(v[ay]) : double(v[ay])};
  }
  if (n == 4) {
    // Convex quad: split along the shorter diagonal that keeps both halves positive.
    const bool c0 = cross(p[0], p[1], p[2]) > 0 && cross(p[0], p[2], p[3]) > 0;
    const bool c1 = cross(p[1], p[2], p[3]) > 0 && cross(p[1], p[3], p[0]) > 0;
    if (c0) {
      out.insert(out.end(), {corners[0], corners[1], corners[2], corners[0], corners[2], corners[3]});
      return;
    }
    if (c1) {
      out.insert(out.end(), {corners[1], corners[2], corners[3], corners[1], corners[3], corners[0]});
      return;
    }
  }
  // Ear clipping over a doubly linked ring.
  std::vector<uint32_t> prev(n), next(n);
  for (size_t i = 0; i < n; ++i) {
    prev[i] = uint32_t((i + n - 1) % n);
    next[i] = uint32_t((i + 1) % n);
  }
  auto is_ear = [&](uint32_t i) {
    const uint32_t a = prev[i], b = i, c = next[i];
    if (cross(p[a], p[b], p[c]) <= 0) return false;  // reflex or collinear
    for (uint32_t j = next[c]; j != a; j = next[j]) {
      if (same(p[j], p[a]) || same(p[j], p[b]) || same(p[j], p[c])) continue;
      if (in_triangle(p[a], p[b], p[c], p[j])) return false;
    }
    return true;
  };
  size_t remaining = n;
  uint32_t i = 0;
  size_t stall = 0;
  int pass = 0;  // 0: strict ears; 1: also zero-area corners; 2: anything (fan fallback)
  while (remaining > 3) {
    bool clip = false;
    if (pass == 0)
      clip = is_ear(i);
    else if (pass == 1)
      clip = cross(p[prev[i]], p[i], p[next[i]]) == 0 || is_ear(i);
    else
      clip = true;
    if (clip) {
      out.insert(out.end(), {corners[prev[i]], corners[i], corners[next[i]]});
      next[prev[i]] = next[i];
      prev[next[i]] = prev[i];
      --remaining;
      i = next[i];
      stall = 0;
      pass = 0;
      continue;
    }
    i = next[i];
    if (++stall >= remaining) {
      ++pass;
      stall = 0;
    }
  }
  out.insert(out.end(), {corners[prev[i]], corners[i], corners[next[i]]});
}

}  // namespace sokudo
