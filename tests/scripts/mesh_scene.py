#!/usr/bin/python3
"""Independent references for the meshlet rendering tests (numpy + PIL only).

  mesh_scene.py sphere CX CY CZ R OUT.obj          a UV sphere (outward, counter-clockwise faces)
  mesh_scene.py slabs N Z0 Z1 VALUE OUT.raw         an N^3 u8 volume (z, y, x order), VALUE in z0 <= z < z1
  mesh_scene.py phong IMG.png CX CY R               a +z ortho view of the sphere (1 pixel per unit):
        inside the disk (one pixel in from its edge) every pixel is opaque and its colour is the
        head-light Phong of the exact sphere normal (part colour 0) within a tolerance for the
        facetted sphere's interpolated normals; outside (one pixel out) it is black
  mesh_scene.py occlusion MIX.png MESH.png CX CY R FRONT OUTSIDE   a +z ortho MIP of sphere + volume:
        inside the disk it is the mesh (MESH.png) under the grey in front of it (g + (1 - g) * mesh,
        g = FRONT / 255, within 2 levels): what lies behind the sphere is hidden; outside the disk
        it is the volume's MIP, OUTSIDE (where x >= 4, the volume's empty margin excluded)
  mesh_scene.py hidden MIX.png EMPTY.png             any view: wherever EMPTY.png (the same mesh in an
        empty volume) shows the surface, one pixel in from its silhouette, MIX.png shows it unchanged
        (within 1 level): the volume behind the surface is hidden
  mesh_scene.py same A.png B.png TOL FRACTION        at most FRACTION of the pixels differ by more than TOL
  mesh_scene.py halves STEREO.png LEFT.png RIGHT.png each half equals the mono picture exactly
Prints a one-line summary; exit status 0 on success, 1 on mismatch.
"""
import sys

import numpy as np
from PIL import Image

PART0 = np.array([0.85, 0.62, 0.35])  # palette entry 0 of player/mesh_renderer.cpp


def load(path):
    return np.asarray(Image.open(path).convert("RGBA")).astype(np.int32)


def uv_sphere_obj(out, place, nu=128, nv=64):
    """A UV sphere written as OBJ, each unit-sphere point moved by place(p) (outward,
    counter-clockwise faces for any orientation-keeping place)."""
    with open(out, "w") as f:
        for j in range(nv + 1):
            th = np.pi * j / nv
            for i in range(nu):
                ph = 2 * np.pi * i / nu
                p = place(np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)]))
                f.write("v %.9f %.9f %.9f\n" % tuple(p))

        def idx(i, j):
            return j * nu + (i % nu) + 1

        for j in range(nv):
            for i in range(nu):
                a, b, cc, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
                if j > 0:
                    f.write("f %d %d %d\n" % (a, d, b))
                if j < nv - 1:
                    f.write("f %d %d %d\n" % (b, d, cc))


def sphere(cx, cy, cz, r, out, nu=128, nv=64):
    c = np.array([cx, cy, cz])
    uv_sphere_obj(out, lambda p: c + r * p, nu, nv)
    print("sphere: %d x %d, centre %s radius %g" % (nu, nv, c, r))
    return 0


def slabs(n, z0, z1, value, out):
    v = np.zeros((n, n, n), np.uint8)
    v[z0:z1] = value
    v[:, :, :4] = 0  # an empty margin: there the MIP is 0 and only the mesh shows
    v.tofile(out)
    return 0


def disk_masks(h, w, cx, cy, r):
    yy, xx = np.mgrid[0:h, 0:w]
    d = np.hypot(xx + 0.5 - cx, yy + 0.5 - cy)
    return d, d < r - 1.0, d > r + 1.0


def phong(img, cx, cy, r):
    a = load(img)
    h, w, _ = a.shape
    d, inside, outside = disk_masks(h, w, cx, cy, r)
    diff = np.sqrt(np.clip(1 - (d / r) ** 2, 0, 1))
    spec = np.maximum(2 * diff * diff - 1, 0) ** 32
    ref = np.clip(PART0[None, None, :] * (0.2 + 0.8 * diff[..., None]) + 0.2 * spec[..., None], 0, 1) * 255
    err = np.abs(a[..., :3] - ref)[inside]
    bad = []
    if (a[..., 3][inside] != 255).any():
        bad.append("transparent pixels inside the disk")
    if (a[..., :3][outside] != 0).any():
        bad.append("coloured pixels outside the disk")
    # The interpolated normals of a 128 x 64 sphere differ from the exact ones by about a degree;
    # the specular lobe (exponent 32) turns that into a few levels near the highlight.
    if err.max() > 8:
        bad.append("shading off by %d levels (mean %.2f)" % (err.max(), err.mean()))
    print("phong: %d pixels inside, max error %d, mean %.2f %s" % (inside.sum(), err.max(), err.mean(), "; ".join(bad)))
    return 1 if bad else 0


def occlusion(mix, mesh, cx, cy, r, front, grey):
    a, m = load(mix), load(mesh)
    h, w, _ = a.shape
    _, inside, outside = disk_masks(h, w, cx, cy, r)
    g = front / 255.0
    expect_in = np.round(255 * (g + (1 - g) * m[..., :3] / 255.0))
    err_in = np.abs(a[..., :3] - expect_in)[inside]
    xx = np.mgrid[0:h, 0:w][1]
    vol = outside & (xx >= 4)
    err_out = np.abs(a[..., :3] - grey)[vol]
    ok = err_in.max() <= 2 and err_out.max() <= 1 and (m[..., 3][inside] == 255).all()
    print("occlusion: inside max error %d (%d px), outside max error %d (%d px)" %
          (err_in.max(), inside.sum(), err_out.max(), vol.sum()))
    return 0 if ok else 1


def hidden(mix, empty):
    a, e = load(mix), load(empty)
    surf = (e[..., :3] > 0).any(axis=2)
    core = surf.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            core &= np.roll(np.roll(surf, dy, 0), dx, 1)
    err = np.abs(a - e).max(axis=2)[core]
    differ = int((np.abs(a - e).max(axis=2) > 1).sum())
    print("hidden: %d surface pixels, max difference there %d; %d pixels differ elsewhere" %
          (core.sum(), err.max() if core.any() else -1, differ))
    return 0 if core.sum() > 20 and err.max() <= 1 and differ > 0 else 1


def same(a_path, b_path, tol, fraction):
    a, b = load(a_path), load(b_path)
    if a.shape != b.shape:
        print("same: shapes differ", a.shape, b.shape)
        return 1
    d = np.abs(a - b).max(axis=2)
    n = int((d > tol).sum())
    frac = n / d.size
    print("same: %d of %d pixels differ by more than %d (%.4f%%), max %d, opaque %d" %
          (n, d.size, tol, 100 * frac, d.max(), int((a[..., 3] > 0).sum())))
    return 0 if frac <= fraction and (a[..., 3] > 0).any() else 1


def halves(stereo, left, right):
    s, l, r = load(stereo), load(left), load(right)
    w = l.shape[1]
    if s.shape[1] != 2 * w or s.shape[0] != l.shape[0]:
        print("halves: stereo picture is", s.shape, "mono", l.shape)
        return 1
    dl, dr = np.abs(s[:, :w] - l).max(), np.abs(s[:, w:] - r).max()
    differ = np.abs(l - r).max()
    print("halves: left %d, right %d (the eyes differ by up to %d)" % (dl, dr, differ))
    return 0 if dl == 0 and dr == 0 and differ > 0 else 1


def main():
    cmd, a = sys.argv[1], sys.argv[2:]
    if cmd == "sphere":
        return sphere(float(a[0]), float(a[1]), float(a[2]), float(a[3]), a[4])
    if cmd == "slabs":
        return slabs(int(a[0]), int(a[1]), int(a[2]), int(a[3]), a[4])
    if cmd == "phong":
        return phong(a[0], float(a[1]), float(a[2]), float(a[3]))
    if cmd == "occlusion":
        return occlusion(a[0], a[1], float(a[2]), float(a[3]), float(a[4]), int(a[5]), int(a[6]))
    if cmd == "hidden":
        return hidden(a[0], a[1])
    if cmd == "same":
        return same(a[0], a[1], int(a[2]), float(a[3]))
    if cmd == "halves":
        return halves(a[0], a[1], a[2])
    print("unknown command", cmd)
    return 2


if __name__ == "__main__":
    sys.exit(main())
