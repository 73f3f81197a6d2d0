// Camera in physical units over the volume's box [0, dims * spacing) (voxel i spans [i, i+1) in
// voxels; with spacing 1 the two spaces coincide); ray_setup_in_voxels hands the ray marcher its
// rays in voxel space. Axis views (+x..-z) look along the
// axis; with --ortho they fit the volume's two visible extents inside the image with their
// physical aspect, exactly onto it when the image has that aspect (+z: column = +x, row 0 = y 0). iso looks from the
// (+x,+y,+z) corner. Orbit turns about the image's vertical axis through the target (a turntable); pan moves the
// target; zoom scales.
#pragma once

#include <glm/glm.hpp>

#include <string>

#include "formats/archive/status.h"

namespace sokudo {

struct Camera {
  glm::dvec3 target{0}, forward{0, 0, 1}, right{1, 0, 0}, down{0, 1, 0};
  double radius = 1;  // bounding-sphere radius of the volume
  double zoom = 1;
  bool ortho = false;
  double fit_w = 0, fit_h = 0;        // ortho half extents at zoom 1 (axis views); 0: fit the sphere
  double fov_y = 0.5235987755982988;  // 30 degrees
};

Result<Camera> make_camera(const std::string& view, const double dims[3], bool ortho, double zoom);
// The camera for a view in world space of a box [0, extent) whose axes point along the columns of
// the rotation `to_world` (orthonormal; a reflection flips a volume stored mirrored): the views
// are world axes, the ortho fit is the rotated box's world extent, and the returned camera is
// expressed in the box's own frame, where the rays are cast. With the identity it is make_camera.
Result<Camera> make_world_camera(const std::string& view, const double extent[3], const glm::dmat3& to_world,
                                 bool ortho, double zoom);
void orbit(Camera& c, double yaw_deg, double pitch_deg);
void pan(Camera& c, double right_voxels, double down_voxels);

// The per-pixel ray setup the shader reads (see FrameParams in shaders/raymarch.comp.glsl).
struct RaySetup {
  glm::dvec3 eye{0}, corner{0}, du{0}, dv{0}, forward{0};
  bool ortho = false;
  double footprint = 1;  // ortho: voxels per pixel; perspective: per unit distance
};
RaySetup ray_setup(const Camera& c, uint32_t width, uint32_t height);
// The same rays for a camera in physical units, expressed in voxel space (voxels per physical
// unit per axis, i.e. 1 / spacing): points and directions scale per axis, the ray direction is
// renormalised (distances along a ray, and so --step, are in voxels), and the orthographic
// footprint is the pixel's extent in voxels. With voxels_per_unit 1 it is ray_setup.
RaySetup ray_setup_in_voxels(const Camera& c, uint32_t width, uint32_t height, const glm::dvec3& voxels_per_unit);

// The pixels [x0, x1) x [y0, y1) whose rays can meet the box [lo, hi] (the rays' space), with a
// pixel of margin on each side, clamped to the image; empty (x0 == x1) for an empty box, the whole
// image when a corner lies at or behind the eye plane (perspective).
struct PixelRect {
  uint32_t x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};
PixelRect box_pixel_rect(const RaySetup& r, const glm::dvec3& lo, const glm::dvec3& hi, uint32_t width,
                         uint32_t height);

}  // namespace sokudo
