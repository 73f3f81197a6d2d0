#include "player/mesh_visibility.h"

#include <algorithm>
#include <cmath>

namespace sokudo {

MeshViewSetup mesh_view(const RaySetup& r, uint32_t w, uint32_t h, const glm::dvec3& center, double radius) {
  MeshViewSetup v;
  v.ortho = r.ortho;
  v.forward = glm::normalize(r.forward);
  v.eye = r.eye;
  // Columns: per-column step, per-row step, and the third axis (ortho: ray direction from the
  // corner plane; perspective: the direction to pixel (0, 0)'s corner, so z is the ray parameter).
  const glm::dvec3 origin = r.ortho ? r.corner : r.eye;
  const glm::dmat3 M(r.du, r.dv, r.ortho ? r.forward : r.corner);
  const glm::dmat3 Mi = glm::inverse(M);
  // Depth range over the sphere: the third coordinate of Mi (p - origin).
  const glm::dvec3 row3(Mi[0][2], Mi[1][2], Mi[2][2]);
  const double zc = glm::dot(row3, center - origin), dz = radius * glm::length(row3);
  double zn = zc - dz, zf = zc + dz;
  if (!(zf > 0)) zf = 1;
  glm::dmat4 view(1.0);
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) view[c][k] = Mi[c][k];
  const glm::dvec3 t = -(Mi * origin);
  view[3] = glm::dvec4(t, 1.0);
  glm::dmat4 proj(0.0);  // column-major: proj[col][row]
  if (r.ortho) {
    zn = std::max(zn, 0.0);
    if (!(zf > zn)) zf = zn + 1;
    proj[0][0] = 2.0 / w, proj[3][0] = -1;
    proj[1][1] = 2.0 / h, proj[3][1] = -1;
    proj[2][2] = 1.0 / (zf - zn), proj[3][2] = -zn / (zf - zn);
    proj[3][3] = 1;
  } else {
    zn = std::max(zn, zf * 1e-5);
    // clip = (2x/W - z, 2y/H - z, a z + b, z): ndc depth 0 at zn, 1 at zf.
    const double a = zf / (zf - zn), b = zn * zf / (zn - zf);
    proj[0][0] = 2.0 / w, proj[2][0] = -1;
    proj[1][1] = 2.0 / h, proj[2][1] = -1;
    proj[2][2] = a, proj[3][2] = b;
    proj[2][3] = 1;
  }
  v.view_proj = proj * view;
  // Gribb-Hartmann plane extraction with Vulkan's 0..w depth.
  auto row = [&](int i) {
    return glm::dvec4(v.view_proj[0][i], v.view_proj[1][i], v.view_proj[2][i], v.view_proj[3][i]);
  };
  const glm::dvec4 r0 = row(0), r1 = row(1), r2 = row(2), r3 = row(3);
  v.planes = {r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2};
  for (auto& p : v.planes) {
    const double l = glm::length(glm::dvec3(p));
    if (l > 0) p /= l;
  }
  return v;
}

bool sphere_in_frustum(const MeshViewSetup& v, const glm::dvec3& c, double r) {
  for (const auto& p : v.planes)
    if (glm::dot(glm::dvec3(p), c) + p.w < -r) return false;
  return true;
}

bool cone_faces_away(const MeshViewSetup& v, const glm::dvec3& apex, const glm::dvec3& axis, double cutoff) {
  if (cutoff >= 1) return false;
  const glm::dvec3 dir = v.ortho ? v.forward : glm::normalize(apex - v.eye);
  return glm::dot(dir, axis) >= cutoff;
}

sok::MeshletRecord meshlet_in_scene(const sok::MeshletRecord& m, const SceneMap& map) {
  sok::MeshletRecord s = m;
  const glm::dvec3 c = map.to_scene(glm::dvec3(m.center[0], m.center[1], m.center[2]));
  const glm::dvec3 a = map.to_scene(glm::dvec3(m.cone_apex[0], m.cone_apex[1], m.cone_apex[2]));
  for (int i = 0; i < 3; ++i) s.center[i] = float(c[i]), s.cone_apex[i] = float(a[i]);
  // Float rounding of the moved centre: widen by a few ulps of the coordinates.
  const double ulp = 4 * std::ldexp(1.0, -23) * std::max({std::abs(c.x), std::abs(c.y), std::abs(c.z), 1.0});
  s.radius = float(double(m.radius) * map.max_scale() + ulp);
  if (!map.isotropic()) s.cone_cutoff = 1;
  if (map.rotated() && s.cone_cutoff < 1) {
    const glm::dvec3 ax = glm::normalize(map.to_frame * glm::dvec3(m.cone_axis[0], m.cone_axis[1], m.cone_axis[2]));
    for (int i = 0; i < 3; ++i) s.cone_axis[i] = float(ax[i]);
  }
  return s;
}

std::vector<uint32_t> select_pages(std::span<const sok::MeshPageRecord> pages, const SceneMap& map,
                                   std::span<const MeshViewSetup> views) {
  std::vector<std::pair<double, uint32_t>> hit;
  for (uint32_t i = 0; i < pages.size(); ++i) {
    const auto& p = pages[i];
    const glm::dvec3 c = map.to_scene(glm::dvec3(p.sphere[0], p.sphere[1], p.sphere[2]));
    const double r = double(p.sphere[3]) * map.max_scale() * (1 + 1e-6) + 1e-6;
    double best = -1;
    for (const auto& v : views)
      if (sphere_in_frustum(v, c, r)) {
        const double d = v.ortho ? glm::dot(c - v.eye, v.forward) : glm::length(c - v.eye);
        best = best < 0 ? d : std::min(best, d);
      }
    if (best >= 0 || !views.size()) hit.push_back({best, i});
  }
  std::sort(hit.begin(), hit.end());
  std::vector<uint32_t> out;
  out.reserve(hit.size());
  for (auto& [d, i] : hit) out.push_back(i);
  return out;
}

}  // namespace sokudo
