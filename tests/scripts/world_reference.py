#!/usr/bin/env python3
"""Independent references for the player's world space and lighting (tests/player/test_player_world.cpp).

  world_reference.py smooth RAW X Y Z
      a smooth u8 volume (sums of low-frequency cosines), x fastest
  world_reference.py aniso-mip RAW X Y Z SX SY SZ VIEW PNG LO HI TOL [MIN_COMPARED]
      compare an orthographic MIP PNG (+x, +y or +z view) of RAW with voxel spacing SX x SY x SZ
      against numpy: every pixel centre placed in world space the way the camera documents it (the
      extent fitted inside the image with its physical aspect, centred), the volume interpolated
      bilinearly across the view there (voxel i's value at (i + 0.5) * spacing, clamped at the
      border) and maximised along the view over the voxel centres; pixels outside the extent are
      black. Pixels within one pixel of the extent's edge are not compared. Passes when every
      compared pixel is within TOL grey levels, at least MIN_COMPARED (default 1) were compared, and
      every pixel more than a pixel outside the extent is black.
  world_reference.py interior-diff A.png B.png MEAN MAX
      the pixels bright (> 3) in both pictures, eroded by 3 pixels, differ by at most MEAN grey levels
      on average and MAX at worst
  world_reference.py flat-face PNG TOL
      every covered pixel (alpha > 0) of PNG that is not on the coverage's rim (eroded 1 pixel) has
      the same RGB within TOL levels, and there are at least 1000 of them
  world_reference.py rotated-mip NII PNG THRESHOLD MIN_IOU
      an orthographic +z MIP PNG of a NIfTI whose sform rotates the volume, against nibabel + scipy:
      the image grid is the rotated box's world extent fitted in the image (the camera's rule),
      every pixel's world column sampled every 0.25 world units through the inverse sform
      (trilinear, clamped to the box) and maximised; the silhouettes (> THRESHOLD) must overlap
      with intersection over union >= MIN_IOU
  world_reference.py world-ball RAW
      a 64 x 48 x 24 u8 volume with spacing 0.5 x 1 x 2 and origin (10, 20, 30) holding a ball of
      radius 12 world units at world (26, 44, 54) (200 inside, a one-unit edge)
  world_reference.py registered MESH.png VOLUME.png MIN_IOU
      the surface's coverage (non-black pixels of MESH.png) and the volume's silhouette (> 100 in
      VOLUME.png) overlap with intersection over union >= MIN_IOU (prints the IoU)
  world_reference.py rotated-ellipsoid OUT.nii OUT.obj
      a 48 x 40 x 32 u8 NIfTI (voxels 1 x 1.5 x 2, its sform turning it 30 degrees about z and 20
      about x, translated to (10, -5, 3)) holding an ellipsoid of semi-axes 18, 9, 6 voxels about
      voxel (23.5, 19.5, 15.5), and the OBJ of that ellipsoid's surface in world coordinates
  world_reference.py demo PNG MIN_GEAR MIN_CT
      the demo picture holds at least MIN_GEAR pixels of the gear's part colour (orange: red above
      blue by 60 levels) and MIN_CT of the CT (opaque, red and blue within 25 levels: bone grey)
  world_reference.py ball RAW N RADIUS
      an N^3 u8 ball: 220 inside RADIUS voxels, falling linearly to 0 over 3 voxels outside
  world_reference.py highlight PNG RADIUS_PX
      the brightest pixel of a lit ball seen orthographically along +z, centred, RADIUS_PX pixels in
      radius, must lie within 2 pixels of the brightest point of the documented lighting model
      (player/README.md "Shading": key light towards (-0.5 right, -0.6 down, -1 forward), head light,
      0.2 ambient, 0.55 key and 0.35 head Lambert, 0.3 Blinn-Phong highlight with exponent 40) on a
      perfect sphere of that radius.
"""
import sys

import numpy as np

from player_images import read_png


def smooth(x, y, z):
    zz, yy, xx = np.meshgrid(np.arange(z), np.arange(y), np.arange(x), indexing="ij")
    v = (np.cos(xx / x * 2.1 * np.pi) * np.cos(yy / y * 1.3 * np.pi + 0.4) + np.cos(zz / z * 1.7 * np.pi + 1.0))
    return np.round(127.5 + 60 * v).astype(np.uint8)


def view_axes(view):
    # (right axis, right sign, down axis, view axis) of make_camera in player/camera.cpp.
    return {"+z": (0, 1, 1, 2), "+x": (1, 1, 2, 0), "+y": (0, -1, 2, 1)}[view]


def interp_along(v, axis, pos):
    """v resampled along `axis` at continuous voxel positions pos (value of voxel i at i), clamped."""
    n = v.shape[axis]
    p = np.clip(pos, 0, n - 1)
    i0 = np.floor(p).astype(int)
    i1 = np.minimum(i0 + 1, n - 1)
    f = p - i0
    a, b = np.take(v, i0, axis=axis), np.take(v, i1, axis=axis)
    shape = [1] * v.ndim
    shape[axis] = len(pos)
    return a * (1 - f.reshape(shape)) + b * f.reshape(shape)


def aniso_mip(raw, dims, spacing, view, png, lo, hi, tol, min_compared=1):
    x, y, z = dims
    v = np.fromfile(raw, dtype=np.uint8).reshape(z, y, x).astype(np.float64).transpose(2, 1, 0)  # [x, y, z]
    img = read_png(png)[..., 0].astype(np.float64)
    h, w = img.shape
    ra, rs, da, va = view_axes(view)
    ext = np.array(dims, dtype=float) * np.array(spacing)
    hw, hh = ext[ra] / 2, ext[da] / 2
    if abs(hw - hh * w / h) > 1e-12 * hw:
        hw, hh = (hw, hw * h / w) if hw > hh * w / h else (hh * w / h, hh)
    # World position of pixel centres along the right and down axes (the camera's target is the centre).
    u = ext[ra] / 2 + rs * (-hw + (np.arange(w) + 0.5) * 2 * hw / w)
    d = ext[da] / 2 + (-hh + (np.arange(h) + 0.5) * 2 * hh / h)
    s = interp_along(v, ra, u / spacing[ra] - 0.5)
    s = interp_along(s, da, d / spacing[da] - 0.5)
    m = s.max(axis=va)  # [right, down] in axis order
    m = m if ra < da else m.T
    ref = np.round(255 * np.clip((m.T - lo) / (hi - lo), 0, 1))  # rows = down
    px_u, px_d = 2 * hw / w, 2 * hh / h
    inside_u = (u > px_u) & (u < ext[ra] - px_u)
    inside_d = (d > px_d) & (d < ext[da] - px_d)
    outside_u = (u < -px_u) | (u > ext[ra] + px_u)
    outside_d = (d < -px_d) | (d > ext[da] + px_d)
    inside = inside_d[:, None] & inside_u[None, :]
    outside = outside_d[:, None] | outside_u[None, :]
    diff = np.abs(img - ref)[inside]
    black = img[outside]
    worst = diff.max() if diff.size else 0
    print("aniso-mip %s max_diff=%g compared=%d outside=%d outside_max=%g" %
          (view, worst, diff.size, black.size, black.max() if black.size else 0))
    return 0 if diff.size >= min_compared and worst <= tol and (black.size == 0 or black.max() == 0) else 1


def interior_diff(a_png, b_png, mean_tol, max_tol):
    from scipy.ndimage import binary_erosion
    a = read_png(a_png)[..., 0].astype(np.float64)
    b = read_png(b_png)[..., 0].astype(np.float64)
    m = binary_erosion((a > 3) & (b > 3), iterations=3)
    if m.sum() == 0:
        print("interior-diff: no interior")
        return 1
    d = np.abs(a - b)[m]
    print("interior-diff mean=%.3f max=%g pixels=%d (brightest %g / %g)" % (d.mean(), d.max(), m.sum(), a.max(), b.max()))
    return 0 if d.mean() <= mean_tol and d.max() <= max_tol else 1


def flat_face(png, tol):
    from scipy.ndimage import binary_erosion
    img = read_png(png).astype(np.float64)
    m = binary_erosion(img[..., 3] > 0, iterations=1)
    if m.sum() < 1000:
        print("flat-face: only %d covered pixels" % m.sum())
        return 1
    rgb = img[..., :3][m]
    spread = rgb.max(axis=0) - rgb.min(axis=0)
    print("flat-face pixels=%d rgb spread %s" % (m.sum(), spread))
    return 0 if spread.max() <= tol else 1


def rotated_mip(nii, png, threshold, min_iou):
    import nibabel as nib
    from scipy.ndimage import map_coordinates
    img = nib.load(nii)
    v = np.asarray(img.dataobj).astype(np.float64)  # [x, y, z]
    aff = img.affine
    a, t = aff[:3, :3], aff[:3, 3]
    n = np.array(v.shape[:3], dtype=float)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]) * n - 0.5  # voxel corners
    w = corners @ a.T + t
    lo, hi = w.min(axis=0), w.max(axis=0)
    pic = read_png(png)[..., 0].astype(np.float64)
    h, wd = pic.shape
    hw, hh = (hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2
    if hw > hh * wd / h:
        hh = hw * h / wd
    else:
        hw = hh * wd / h
    cx, cy = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
    xs = cx - hw + (np.arange(wd) + 0.5) * 2 * hw / wd
    ys = cy - hh + (np.arange(h) + 0.5) * 2 * hh / h
    zs = np.arange(lo[2], hi[2], 0.25)
    yy, xx, zz = np.meshgrid(ys, xs, zs, indexing="ij")
    pts = np.stack([xx.ravel(), yy.ravel(), zz.ravel()])
    idx = np.linalg.solve(a, pts - t[:, None])
    inside = np.all((idx >= -0.5) & (idx <= n[:, None] - 0.5), axis=0)
    vals = map_coordinates(v, idx, order=1, mode="nearest") * inside
    ref = vals.reshape(yy.shape).max(axis=2)
    ref = np.round(255 * np.clip(ref / 255.0, 0, 1))
    a_m, b_m = ref > threshold, pic > threshold
    iou = (a_m & b_m).sum() / max((a_m | b_m).sum(), 1)
    print("rotated-mip IoU %.4f (reference %d pixels, picture %d)" % (iou, a_m.sum(), b_m.sum()))
    return 0 if iou >= min_iou and a_m.sum() > 100 else 1


def world_ball(raw):
    nx, ny, nz = 64, 48, 24
    sp, o = np.array([0.5, 1, 2]), np.array([10, 20, 30.0])
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    w = [o[a] + (c + 0.5) * sp[a] for a, c in enumerate((x, y, z))]
    r = np.sqrt((w[0] - 26) ** 2 + (w[1] - 44) ** 2 + (w[2] - 54) ** 2)
    np.round(np.clip(200 * (12.5 - r), 0, 200)).astype(np.uint8).tofile(raw)
    return 0


def registered(mesh_png, vol_png, min_iou):
    m = read_png(mesh_png)[..., :3].max(axis=2) > 20
    v = read_png(vol_png)[..., 0] > 100
    iou = (m & v).sum() / max((m | v).sum(), 1)
    print("registered IoU %.4f (surface %d pixels, volume %d)" % (iou, m.sum(), v.sum()))
    return 0 if iou >= min_iou and v.sum() > 100 else 1


def rotated_ellipsoid(nii, obj):
    import nibabel as nib
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from geometry_reference import rotation
    a = rotation(2, 30) @ rotation(0, 20) @ np.diag([1.0, 1.5, 2.0])
    t = np.array([10.0, -5.0, 3.0])
    c, semi = np.array([23.5, 19.5, 15.5]), np.array([18.0, 9.0, 6.0])
    x, y, z = np.meshgrid(np.arange(48), np.arange(40), np.arange(32), indexing="ij")
    r = np.sqrt(((x - c[0]) / semi[0]) ** 2 + ((y - c[1]) / semi[1]) ** 2 + ((z - c[2]) / semi[2]) ** 2)
    v = np.round(np.clip(200 * (1 - r) * 8 + 100, 0, 200)).astype(np.uint8)  # 100 on the surface
    aff = np.eye(4)
    aff[:3, :3], aff[:3, 3] = a, t
    img = nib.Nifti1Image(v, aff)
    img.set_sform(aff, 1)
    img.set_qform(aff, 1)
    nib.save(img, nii)
    from mesh_scene import uv_sphere_obj
    uv_sphere_obj(obj, lambda q: a @ (c + semi * q) + t)
    return 0


def demo(png, min_gear, min_ct):
    img = read_png(png).astype(np.int32)
    r, b, a = img[..., 0], img[..., 2], img[..., 3]
    gear = ((r - b) > 60) & (a > 200)
    ct = (np.abs(r - b) < 25) & (a > 200) & (r > 20)
    print("demo: gear %d pixels, ct %d pixels" % (gear.sum(), ct.sum()))
    return 0 if gear.sum() >= min_gear and ct.sum() >= min_ct else 1


def ball(raw, n, radius):
    zz, yy, xx = np.meshgrid(*(np.arange(n) + 0.5,) * 3, indexing="ij")
    r = np.sqrt((xx - n / 2) ** 2 + (yy - n / 2) ** 2 + (zz - n / 2) ** 2)
    np.round(np.clip(220 * (1 - (r - radius) / 3), 0, 220)).astype(np.uint8).tofile(raw)
    return 0


def highlight(png, radius):
    img = read_png(png)[..., :3].astype(np.float64).mean(axis=2)
    h, w = img.shape
    yy, xx = np.meshgrid(np.arange(h) + 0.5 - h / 2, np.arange(w) + 0.5 - w / 2, indexing="ij")
    rr = xx ** 2 + yy ** 2
    on = rr < (radius * 0.98) ** 2
    n = np.stack([xx, yy, -np.sqrt(np.maximum(radius ** 2 - rr, 0))], axis=-1) / radius  # world; viewer at -z
    vdir = np.array([0, 0, -1.0])
    l = np.array([-0.5, -0.6, -1.0])
    l /= np.linalg.norm(l)
    hv = (l + vdir) / np.linalg.norm(l + vdir)
    lit = 0.55 * np.maximum(n @ l, 0) + 0.35 * np.maximum(n @ vdir, 0) + 0.3 * np.maximum(n @ hv, 0) ** 40
    lit = np.where(on, lit, -1)
    want = np.unravel_index(np.argmax(lit), lit.shape)
    got = np.unravel_index(np.argmax(np.where(on, img, -1)), img.shape)
    dist = np.hypot(want[0] - got[0], want[1] - got[1])
    print("highlight predicted (row %d, col %d) found (row %d, col %d) distance %.2f px" % (*want, *got, dist))
    return 0 if dist <= 2 else 1


def main():
    a = sys.argv
    if a[1] == "smooth":
        smooth(int(a[3]), int(a[4]), int(a[5])).tofile(a[2])
        return 0
    if a[1] == "aniso-mip":
        return aniso_mip(a[2], [int(v) for v in a[3:6]], [float(v) for v in a[6:9]], a[9], a[10], float(a[11]),
                         float(a[12]), float(a[13]), int(a[14]) if len(a) > 14 else 1)
    if a[1] == "interior-diff":
        return interior_diff(a[2], a[3], float(a[4]), float(a[5]))
    if a[1] == "flat-face":
        return flat_face(a[2], float(a[3]))
    if a[1] == "rotated-mip":
        return rotated_mip(a[2], a[3], float(a[4]), float(a[5]))
    if a[1] == "world-ball":
        return world_ball(a[2])
    if a[1] == "registered":
        return registered(a[2], a[3], float(a[4]))
    if a[1] == "rotated-ellipsoid":
        return rotated_ellipsoid(a[2], a[3])
    if a[1] == "demo":
        return demo(a[2], int(a[3]), int(a[4]))
    if a[1] == "ball":
        return ball(a[2], int(a[3]), float(a[4]))
    if a[1] == "highlight":
        return highlight(a[2], float(a[3]))
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main())
