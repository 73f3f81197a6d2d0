#include "player/brick_visibility.h"

#include <algorithm>
#include <cmath>

#include "formats/archive/volume_view.h"
#include "shaders/config.h"

namespace sokudo {

BrickTable::BrickTable(const VolumeView& v, uint32_t t) : t_(t) {
  uint32_t first = 0;
  const uint32_t nl = std::min<uint32_t>(v.levels(), SOKUDO_MAX_LEVELS);
  for (uint32_t l = 0; l < nl; ++l) {
    const auto& lr = v.level(t, l);
    LevelLayout L{{lr.grid[0], lr.grid[1], lr.grid[2]}, {lr.dims[0], lr.dims[1], lr.dims[2]}, first};
    levels_.push_back(L);
    first += uint32_t(lr.brick_count);
  }
  info_.resize(first);
  const double fill = v.params().empty_fill;
  for (uint32_t l = 0; l < nl; ++l) {
    const auto& L = levels_[l];
    auto bricks = v.bricks(t, l);
    auto own = [&](int64_t i, double& mn, double& mx, bool& constant) {
      const auto& e = bricks[size_t(i)];
      if (e.state == uint8_t(sok::BrickState::kEmpty))
        mn = mx = fill, constant = true;
      else
        mn = e.min, mx = e.max, constant = e.state == uint8_t(sok::BrickState::kConstant) || e.min == e.max;
    };
    const int64_t gx = L.grid[0], gy = L.grid[1], gz = L.grid[2];
    for (int64_t z = 0; z < gz; ++z)
      for (int64_t y = 0; y < gy; ++y)
        for (int64_t x = 0; x < gx; ++x) {
          const int64_t i = x + gx * (y + gy * z);
          double mn, mx;
          bool constant;
          own(i, mn, mx, constant);
          const double value = mn, omin = mn, omax = mx;
          bool uniform = constant;
          for (int64_t dz = -1; dz <= 1; ++dz)
            for (int64_t dy = -1; dy <= 1; ++dy)
              for (int64_t dx = -1; dx <= 1; ++dx) {
                const int64_t X = x + dx, Y = y + dy, Z = z + dz;
                if ((dx | dy | dz) == 0 || X < 0 || Y < 0 || Z < 0 || X >= gx || Y >= gy || Z >= gz) continue;
                double a, b;
                bool c;
                own(X + gx * (Y + gy * Z), a, b, c);
                mn = std::min(mn, a), mx = std::max(mx, b);
                if (!c || a != value) uniform = false;
              }
          info_[L.first + uint32_t(i)] =
              BrickInfo{float(mn), float(mx), float(omin), float(omax), float(value), uniform, uniform};
        }
  }
  std::vector<uint32_t> nb;
  for (uint32_t e = 0; e < info_.size(); ++e) {
    if (!info_[e].uniform) continue;
    neighbours(e, nb);
    for (uint32_t n : nb)
      if (!info_[n].uniform) info_[e].uniform2 = false;
  }
  for (const BrickInfo& b : info_) slot_bricks_[0] += !b.uniform, slot_bricks_[1] += !b.uniform2;
  link_parents();
}

void BrickTable::link_parents() {
  // Brick boundaries nest: level l's brick (x, y, z) lies inside level l + 1's (x/2, y/2, z/2).
  parent_.assign(info_.size(), kNoParent);
  for (size_t l = 0; l + 1 < levels_.size(); ++l) {
    const auto &L = levels_[l], &P = levels_[l + 1];
    for (uint32_t z = 0; z < L.grid[2]; ++z)
      for (uint32_t y = 0; y < L.grid[1]; ++y)
        for (uint32_t x = 0; x < L.grid[0]; ++x) {
          const uint32_t px = std::min(x >> 1, P.grid[0] - 1), py = std::min(y >> 1, P.grid[1] - 1),
                         pz = std::min(z >> 1, P.grid[2] - 1);
          parent_[L.first + x + L.grid[0] * (y + L.grid[1] * z)] = P.first + px + P.grid[0] * (py + P.grid[1] * pz);
        }
  }
}

void BrickTable::neighbours(uint32_t entry, std::vector<uint32_t>& out) const {
  out.clear();
  const BrickKey k = key(entry);
  const auto& L = levels_[k.level];
  uint32_t b[3];
  brick_coords(entry, b);
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int64_t x = int64_t(b[0]) + dx, y = int64_t(b[1]) + dy, z = int64_t(b[2]) + dz;
        if ((dx | dy | dz) == 0 || x < 0 || y < 0 || z < 0 || x >= L.grid[0] || y >= L.grid[1] || z >= L.grid[2])
          continue;
        out.push_back(L.first + uint32_t(x + int64_t(L.grid[0]) * (y + int64_t(L.grid[1]) * z)));
      }
}

BrickKey BrickTable::key(uint32_t entry) const {
  uint32_t l = 0;
  while (l + 1 < levels_.size() && levels_[l + 1].first <= entry) ++l;
  return BrickKey{t_, l, entry - levels_[l].first};
}

void BrickTable::brick_coords(uint32_t entry, uint32_t out[3]) const {
  const BrickKey k = key(entry);
  const auto& L = levels_[k.level];
  out[0] = uint32_t(k.index % L.grid[0]);
  out[1] = uint32_t((k.index / L.grid[0]) % L.grid[1]);
  out[2] = uint32_t(k.index / (uint64_t(L.grid[0]) * L.grid[1]));
}

bool range_clear(const SkipRule& r, double lo, double hi) {
  if (!r.enabled) return false;
  if (r.mode == SOKUDO_MODE_MIP) return hi <= r.lo;
  if (r.mode == SOKUDO_MODE_ISO) return hi < r.iso || lo > r.iso;
  const double span = r.hi > r.lo ? r.hi - r.lo : 1;
  return r.tf->max_alpha((lo - r.lo) / span, (hi - r.lo) / span) <= 0.0f;
}

std::vector<uint8_t> skip_flags(const BrickTable& table, const SkipRule& r) {
  std::vector<uint8_t> out(table.entries(), 0);
  for (uint32_t e = 0; e < table.entries(); ++e) out[e] = range_clear(r, table.info(e).dmin, table.info(e).dmax);
  return out;
}

int lod_at(const ViewQuery& q, double t, int levels) {
  const double fp = q.rays.ortho ? q.rays.footprint : q.rays.footprint * std::max(t, 1e-3);
  const int l = int(std::floor(std::log2(std::max(fp, 1.0)) + q.lod_bias));
  return std::clamp(l, 0, levels - 1);
}

namespace {

struct Plane {
  glm::dvec3 n;
  double d;  // inside: dot(n, p) + d >= 0
};

std::vector<Plane> frustum(const ViewQuery& q) {
  const auto& r = q.rays;
  const glm::dvec3 c00 = r.corner, c10 = r.corner + r.du * double(q.width), c01 = r.corner + r.dv * double(q.height);
  const glm::dvec3 c11 = c10 + r.dv * double(q.height);
  std::vector<Plane> p;
  if (r.ortho) {
    const glm::dvec3 ru = glm::normalize(r.du), rv = glm::normalize(r.dv);
    p.push_back({ru, -glm::dot(ru, c00)});
    p.push_back({-ru, glm::dot(ru, c10)});
    p.push_back({rv, -glm::dot(rv, c00)});
    p.push_back({-rv, glm::dot(rv, c01)});
    p.push_back({r.forward, -glm::dot(r.forward, r.eye)});
  } else {
    // Corner directions (unit distance); planes through the eye.
    auto add = [&](glm::dvec3 a, glm::dvec3 b, glm::dvec3 inside) {
      glm::dvec3 n = glm::normalize(glm::cross(a, b));
      if (glm::dot(n, inside) < 0) n = -n;
      p.push_back({n, -glm::dot(n, r.eye)});
    };
    const glm::dvec3 mid = r.corner + r.du * (q.width * 0.5) + r.dv * (q.height * 0.5);
    add(c00, c01, mid);
    add(c10, c11, mid);
    add(c00, c10, mid);
    add(c01, c11, mid);
  }
  return p;
}

bool box_in(const std::vector<Plane>& planes, const glm::dvec3& lo, const glm::dvec3& hi) {
  for (const auto& pl : planes) {
    const glm::dvec3 v(pl.n.x >= 0 ? hi.x : lo.x, pl.n.y >= 0 ? hi.y : lo.y, pl.n.z >= 0 ? hi.z : lo.z);
    if (glm::dot(pl.n, v) + pl.d < 0) return false;
  }
  return true;
}

// The view's frustum and clip box (clipped to the volume), in level-0 voxels.
struct ViewBounds {
  std::vector<Plane> planes;
  glm::dvec3 clip_lo, clip_hi;
};

ViewBounds view_bounds(const BrickTable& table, const ViewQuery& q) {
  const auto& L0 = table.levels()[0];
  const glm::dvec3 dims0(double(L0.dims[0]), double(L0.dims[1]), double(L0.dims[2]));
  return {frustum(q), glm::max(glm::dvec3(q.clip_lo[0], q.clip_lo[1], q.clip_lo[2]), glm::dvec3(0)),
          glm::min(glm::dvec3(q.clip_hi[0], q.clip_hi[1], q.clip_hi[2]), dims0)};
}

// Whether brick b of `level` can be sampled: its box, clipped to the clip box widened by
// `clip_margin` level voxels, is not empty and meets the frustum widened by one level voxel
// (trilinear samples near a face read one voxel beyond). lo/hi: the clipped box.
bool brick_in_view(const ViewBounds& v, int level, const uint32_t b[3], double clip_margin, glm::dvec3& lo,
                   glm::dvec3& hi) {
  const glm::dvec3 B(SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z);
  const double scale = std::ldexp(1.0, level);
  lo = glm::dvec3(b[0], b[1], b[2]) * B * scale, hi = lo + B * scale;
  lo = glm::max(lo, v.clip_lo - clip_margin * scale), hi = glm::min(hi, v.clip_hi + clip_margin * scale);
  if (lo.x >= hi.x || lo.y >= hi.y || lo.z >= hi.z) return false;
  return box_in(v.planes, lo - scale, hi + scale);
}

}  // namespace

std::vector<uint8_t> skip_reach(const BrickTable& t, const std::vector<uint8_t>& skip) {
  const auto& lv = t.levels();
  std::vector<uint8_t> reach(t.entries(), 0), all(t.entries(), 0);
  auto level_end = [&](size_t l) { return l + 1 < lv.size() ? lv[l + 1].first : t.entries(); };
  for (size_t L = 0; L + 1 < lv.size(); ++L) {
    std::vector<uint32_t> climbing, anc;  // skipped level-L entries still climbing, their ancestors
    for (uint32_t e = lv[L].first; e < level_end(L); ++e)
      if (skip[e]) climbing.push_back(e), anc.push_back(e);
    for (uint32_t e = lv[L].first; e < level_end(L); ++e) all[e] = skip[e];
    for (size_t k = 1; L + k < lv.size() && k <= 15 && !climbing.empty(); ++k) {
      // all[p] for level L + k: every level-L brick under p is skipped.
      for (uint32_t p = lv[L + k].first; p < level_end(L + k); ++p) all[p] = 1;
      for (uint32_t c = lv[L + k - 1].first; c < level_end(L + k - 1); ++c) all[t.parent(c)] &= all[c];
      size_t n = 0;
      for (size_t i = 0; i < climbing.size(); ++i) {
        anc[i] = t.parent(anc[i]);
        if (!all[anc[i]]) continue;
        reach[climbing[i]] = uint8_t(k);
        climbing[n] = climbing[i], anc[n] = anc[i], ++n;
      }
      climbing.resize(n), anc.resize(n);
    }
  }
  return reach;
}

std::vector<Box> content_boxes(const BrickTable& t, const std::vector<uint8_t>& skip, const SkipRule& rule) {
  std::vector<Box> out(t.levels().size());
  const glm::dvec3 brick(SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z);
  auto add = [&](uint32_t l, const glm::dvec3& lo, const glm::dvec3& hi) {
    out[l].lo = glm::min(out[l].lo, lo), out[l].hi = glm::max(out[l].hi, hi);
  };
  std::vector<uint32_t> nb;
  for (uint32_t e = 0; e < t.entries(); ++e) {
    if (skip[e]) continue;  // clear over its dilated range: no sample in it contributes
    uint32_t b[3];
    t.brick_coords(e, b);
    const uint32_t l = t.key(e).level;
    const double scale = std::ldexp(1.0, int(l));
    const glm::dvec3 blo = glm::dvec3(b[0], b[1], b[2]) * brick * scale, bhi = blo + brick * scale;
    const BrickInfo& own = t.info(e);
    if (!range_clear(rule, own.omin, own.omax)) {
      add(l, blo, bhi);
      continue;
    }
    t.neighbours(e, nb);
    for (uint32_t n : nb) {
      const BrickInfo& o = t.info(n);
      if (range_clear(rule, std::min(own.omin, o.omin), std::max(own.omax, o.omax))) continue;
      uint32_t c[3];
      t.brick_coords(n, c);
      const glm::dvec3 nlo = glm::dvec3(c[0], c[1], c[2]) * brick * scale - scale,
                       nhi = nlo + brick * scale + 2 * scale;
      add(l, glm::max(blo, nlo), glm::min(bhi, nhi));  // the band of e within a voxel of n
    }
  }
  return out;
}

std::vector<uint32_t> select_visible(const BrickTable& table, const std::vector<uint8_t>& skip, const ViewQuery& q) {
  const auto& levels = table.levels();
  const int nl = int(levels.size());
  const ViewBounds view = view_bounds(table, q);
  struct Hit {
    uint32_t entry;
    int level;
    double dist;
  };
  std::vector<Hit> hits;
  struct Node {
    int level;
    uint32_t b[3];
  };
  std::vector<Node> stack;
  const auto& top = levels[size_t(nl - 1)];
  for (uint32_t z = 0; z < top.grid[2]; ++z)
    for (uint32_t y = 0; y < top.grid[1]; ++y)
      for (uint32_t x = 0; x < top.grid[0]; ++x) stack.push_back({nl - 1, {x, y, z}});
  while (!stack.empty()) {
    Node n = stack.back();
    stack.pop_back();
    const auto& L = levels[size_t(n.level)];
    if (n.b[0] >= L.grid[0] || n.b[1] >= L.grid[1] || n.b[2] >= L.grid[2]) continue;
    glm::dvec3 lo, hi;
    if (!brick_in_view(view, n.level, n.b, 0, lo, hi)) continue;
    double dmin, dmax;
    if (q.rays.ortho) {
      dmin = dmax = 0;
    } else {
      const glm::dvec3 e = q.rays.eye;
      const glm::dvec3 nearest = glm::clamp(e, lo, hi);
      dmin = glm::length(nearest - e);
      const glm::dvec3 far(e.x < (lo.x + hi.x) / 2 ? hi.x : lo.x, e.y < (lo.y + hi.y) / 2 ? hi.y : lo.y,
                           e.z < (lo.z + hi.z) / 2 ? hi.z : lo.z);
      dmax = glm::length(far - e);
    }
    const int lmin = lod_at(q, dmin, nl), lmax = lod_at(q, dmax, nl);
    const uint32_t entry = L.first + n.b[0] + L.grid[0] * (n.b[1] + L.grid[1] * n.b[2]);
    if (lmin <= n.level && n.level <= lmax && !skip[entry] && !table.info(entry).uniform)
      hits.push_back({entry, n.level, dmin});
    if (lmin < n.level)
      for (uint32_t c = 0; c < 8; ++c)
        stack.push_back({n.level - 1, {n.b[0] * 2 + (c & 1), n.b[1] * 2 + ((c >> 1) & 1), n.b[2] * 2 + (c >> 2)}});
  }
  std::sort(hits.begin(), hits.end(),
            [](const Hit& a, const Hit& b) { return a.level != b.level ? a.level > b.level : a.dist < b.dist; });
  std::vector<uint32_t> out;
  out.reserve(hits.size());
  for (const auto& h : hits) out.push_back(h.entry);
  return out;
}

std::vector<uint32_t> filter_support(const BrickTable& table, const std::vector<uint32_t>& visible,
                                     const ViewQuery& q) {
  const ViewBounds view = view_bounds(table, q);
  std::vector<uint8_t> seen(table.entries(), 0);
  for (uint32_t e : visible) seen[e] = 1;
  std::vector<uint32_t> out, nb;
  uint32_t b[3];
  glm::dvec3 lo, hi;
  for (uint32_t v : visible) {
    table.neighbours(v, nb);
    for (uint32_t e : nb) {
      if (seen[e] || table.info(e).uniform2) continue;
      seen[e] = 1;
      // A visible brick's samples read one voxel into the neighbour, also past the clip box.
      table.brick_coords(e, b);
      if (brick_in_view(view, int(table.key(e).level), b, 1, lo, hi)) out.push_back(e);
    }
  }
  return out;
}

}  // namespace sokudo
