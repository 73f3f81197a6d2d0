#include "player/camera.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <glm/glm.hpp>

namespace sokudo {

// The corner a diagonal view looks from: "iso" is "+x+y+z"; any of the eight "[+-]x[+-]y[+-]z".
static std::optional<glm::dvec3> diagonal_view(const std::string& view) {
  if (view == "iso") return glm::dvec3(1, 1, 1);
  if (view.size() != 6) return std::nullopt;
  glm::dvec3 c;
  for (int a = 0; a < 3; ++a) {
    const char s = view[size_t(2 * a)], n = view[size_t(2 * a + 1)];
    if ((s != '+' && s != '-') || n != "xyz"[a]) return std::nullopt;
    c[a] = s == '+' ? 1 : -1;
  }
  return c;
}

Result<Camera> make_camera(const std::string& view, const double dims[3], bool ortho, double zoom) {
  Camera c;
  const glm::dvec3 d(dims[0], dims[1], dims[2]);
  c.target = d * 0.5;
  c.radius = glm::length(d) * 0.5;
  c.ortho = ortho;
  c.zoom = zoom > 0 ? zoom : 1;
  const glm::dvec3 X(1, 0, 0), Y(0, 1, 0), Z(0, 0, 1);
  bool axis = true;
  if (view == "+z")
    c.forward = Z, c.right = X, c.down = Y;
  else if (view == "-z")
    c.forward = -Z, c.right = -X, c.down = Y;
  else if (view == "+x")
    c.forward = X, c.right = Y, c.down = Z;
  else if (view == "-x")
    c.forward = -X, c.right = -Y, c.down = Z;
  else if (view == "+y")
    c.forward = Y, c.right = -X, c.down = Z;
  else if (view == "-y")
    c.forward = -Y, c.right = X, c.down = Z;
  else if (auto corner = diagonal_view(view)) {
    axis = false;
    c.forward = glm::normalize(-*corner);
    c.down = glm::normalize(glm::dvec3(0, 0, 1) - c.forward * glm::dot(glm::dvec3(0, 0, 1), c.forward));
    c.right = glm::cross(c.down, c.forward);
  } else {
    return error(ErrorCode::kInvalidArgument,
                 "--view: expected +x, -x, +y, -y, +z, -z, iso or a corner such as -x+y+z, got '" + view + "'");
  }
  if (axis) {
    c.fit_w = std::abs(glm::dot(d, c.right)) * 0.5;
    c.fit_h = std::abs(glm::dot(d, c.down)) * 0.5;
  }
  return c;
}

Result<Camera> make_world_camera(const std::string& view, const double extent[3], const glm::dmat3& to_world,
                                 bool ortho, double zoom) {
  const glm::dvec3 e(extent[0], extent[1], extent[2]);
  // The rotated box's world extent: along each world axis, the sum of the edges' projections.
  double world[3];
  for (int r = 0; r < 3; ++r)
    world[r] = std::abs(to_world[0][r]) * e.x + std::abs(to_world[1][r]) * e.y + std::abs(to_world[2][r]) * e.z;
  auto c = make_camera(view, world, ortho, zoom);
  if (!c) return c;
  const glm::dmat3 to_local = glm::transpose(to_world);
  c->target = e * 0.5;
  c->radius = glm::length(e) * 0.5;
  c->forward = to_local * c->forward, c->right = to_local * c->right, c->down = to_local * c->down;
  return c;
}

static glm::dvec3 rotate(const glm::dvec3& v, const glm::dvec3& axis, double rad) {
  // Rodrigues' rotation formula.
  const double cs = std::cos(rad), sn = std::sin(rad);
  return v * cs + glm::cross(axis, v) * sn + axis * glm::dot(axis, v) * (1 - cs);
}

void orbit(Camera& c, double yaw_deg, double pitch_deg) {
  const double kRad = 3.14159265358979323846 / 180.0;
  if (yaw_deg != 0) {
    c.forward = glm::normalize(rotate(c.forward, c.down, yaw_deg * kRad));
    c.right = glm::normalize(rotate(c.right, c.down, yaw_deg * kRad));
  }
  if (pitch_deg != 0) {
    c.forward = glm::normalize(rotate(c.forward, c.right, pitch_deg * kRad));
    c.down = glm::normalize(rotate(c.down, c.right, pitch_deg * kRad));
  }
}

void pan(Camera& c, double r, double d) { c.target += c.right * r + c.down * d; }

RaySetup ray_setup(const Camera& c, uint32_t w, uint32_t h) {
  RaySetup s;
  s.ortho = c.ortho;
  s.forward = c.forward;
  const double aspect = double(w) / double(h);
  if (c.ortho) {
    double hw = c.fit_w, hh = c.fit_h;
    if (hw <= 0 || hh <= 0) {
      hh = c.radius, hw = c.radius * aspect;
    } else if (std::abs(hw - hh * aspect) > 1e-12 * hw) {
      // The extent fitted inside the image with its physical aspect (an image of the extent's own
      // aspect keeps both half extents exactly, so voxel centres stay on pixel centres).
      if (hw > hh * aspect)
        hh = hw / aspect;
      else
        hw = hh * aspect;
    }
    hw /= c.zoom, hh /= c.zoom;
    // Rays start on a plane outside the bounding sphere, at an integer distance, so an
    // axis-aligned view enters the volume at exactly 0.
    const double back = std::ceil(c.radius) + 1;
    s.eye = c.target - c.forward * back;
    s.corner = s.eye - c.right * hw - c.down * hh;
    s.du = c.right * (2 * hw / w);
    s.dv = c.down * (2 * hh / h);
    s.footprint = std::max(2 * hw / w, 2 * hh / h);
  } else {
    const double t = std::tan(c.fov_y * 0.5);
    const double dist = c.radius / std::sin(c.fov_y * 0.5) / c.zoom;
    s.eye = c.target - c.forward * dist;
    s.corner = c.forward - c.right * (t * aspect) - c.down * t;
    s.du = c.right * (2 * t * aspect / w);
    s.dv = c.down * (2 * t / h);
    s.footprint = 2 * t / h;
  }
  return s;
}

RaySetup ray_setup_in_voxels(const Camera& c, uint32_t w, uint32_t h, const glm::dvec3& k) {
  RaySetup s = ray_setup(c, w, h);
  if (k == glm::dvec3(1.0)) return s;
  s.eye *= k;
  s.corner *= k;  // ortho: a point; perspective: a direction (both scale per axis)
  s.du *= k;
  s.dv *= k;
  s.forward = glm::normalize(s.forward * k);
  if (s.ortho) {
    s.footprint = std::max(glm::length(s.du), glm::length(s.dv));
  } else {
    // Per unit of voxel-space distance: a pixel's physical size f * D at physical distance D is
    // f * D * k_across voxels, at a voxel distance of D * k_along.
    s.footprint *= std::max(glm::length(c.down * k), glm::length(c.right * k)) / glm::length(c.forward * k);
  }
  return s;
}

PixelRect box_pixel_rect(const RaySetup& r, const glm::dvec3& lo, const glm::dvec3& hi, uint32_t w, uint32_t h) {
  const PixelRect all{0, 0, w, h};
  if (!(lo.x <= hi.x && lo.y <= hi.y && lo.z <= hi.z)) return PixelRect{};
  // Pixel centre (cx, cy) = (i + 0.5, j + 0.5). Perspective: P - eye = a (corner + cx du + cy dv)
  // with a > 0; orthographic: P = corner + cx du + cy dv + t forward.
  const glm::dmat3 m = r.ortho ? glm::dmat3(r.du, r.dv, r.forward) : glm::dmat3(r.corner, r.du, r.dv);
  if (std::abs(glm::determinant(m)) < 1e-300) return all;
  const glm::dmat3 inv = glm::inverse(m);
  double x_lo = 1e300, x_hi = -1e300, y_lo = 1e300, y_hi = -1e300;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 p(c & 1 ? hi.x : lo.x, c & 2 ? hi.y : lo.y, c & 4 ? hi.z : lo.z);
    const glm::dvec3 q = inv * (p - (r.ortho ? r.corner : r.eye));
    double cx = q.x, cy = q.y;
    if (!r.ortho) {
      if (q.x <= 1e-9 * glm::length(p - r.eye)) return all;
      cx = q.y / q.x, cy = q.z / q.x;
    }
    x_lo = std::min(x_lo, cx), x_hi = std::max(x_hi, cx), y_lo = std::min(y_lo, cy), y_hi = std::max(y_hi, cy);
  }
  auto clamp_to = [](double v, uint32_t n) { return uint32_t(std::clamp(v, 0.0, double(n))); };
  PixelRect out;
  out.x0 = clamp_to(std::floor(x_lo - 0.5) - 1, w), out.x1 = clamp_to(std::ceil(x_hi - 0.5) + 2, w);
  out.y0 = clamp_to(std::floor(y_lo - 0.5) - 1, h), out.y1 = clamp_to(std::ceil(y_hi - 0.5) + 2, h);
  if (out.x1 <= out.x0 || out.y1 <= out.y0) return PixelRect{};
  return out;
}

}  // namespace sokudo
