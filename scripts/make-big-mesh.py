#!/usr/bin/env python3
"""Writes a large CAD-like test mesh for the mesh scale benchmark, a block of rows at a time.

  make-big-mesh.py OUT.stl|OUT.ply|OUT.obj TRIANGLES

The surface is a gear ring: a tube of rounded-square cross-section (a superellipse profile, like
a filleted rectangular section) swept around the z axis, its outer face cut into 48 trapezoidal
teeth with smoothed flanks. It is tessellated as a closed nu x nv grid (nu around the ring, nv
around the profile, nu = 5 nv), 2 triangles per grid cell, written row after row as a CAD
exporter writes its faces. Binary STL (.stl: 50 bytes per facet, corners repeated bitwise
equal so that exact welding recovers the grid), binary little-endian PLY (.ply: float x y z,
uchar/int face lists) or OBJ (.obj: v lines with 6 decimals, then f lines; one group).
Memory stays at a few rows regardless of size.
"""
import sys

import numpy as np


def profile(nv):
    """Closed superellipse (|y/a|^p + |z/b|^p = 1, p = 8): a rounded rectangle, as (y, z)."""
    t = np.linspace(0.0, 2.0 * np.pi, nv, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    p = 8.0
    y = 0.12 * np.sign(c) * np.abs(c) ** (2.0 / p)
    z = 0.05 * np.sign(s) * np.abs(s) ** (2.0 / p)
    return y, z


def ring_radius(u):
    """Base radius plus 48 trapezoidal teeth with smooth flanks (a smoothstep of a triangle wave)."""
    teeth = 48
    w = (u * teeth / (2.0 * np.pi)) % 1.0
    tri = np.clip(np.minimum(w, 1.0 - w) * 4.0 - 0.5, 0.0, 1.0)
    smooth = tri * tri * (3.0 - 2.0 * tri)
    return 1.0, 0.035 * smooth


def rows(nu, nv, i0, i1, py, pz):
    """Vertices of grid rows i0..i1-1 (i taken modulo nu), shape (rows, nv, 3) float32."""
    i = np.arange(i0, i1) % nu
    u = 2.0 * np.pi * i / nu
    base, tooth = ring_radius(u)
    # Teeth only on the outer face (py > 0), blending in with the profile's y.
    outward = np.clip(py / 0.12, 0.0, 1.0) ** 4
    r = base + py[None, :] + tooth[:, None] * outward[None, :]
    x = r * np.cos(u)[:, None]
    y = r * np.sin(u)[:, None]
    z = np.broadcast_to(pz[None, :], r.shape)
    return np.stack([x, y, z], axis=-1).astype(np.float32)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    out, want = sys.argv[1], int(float(sys.argv[2]))
    nv = max(4, int(round(np.sqrt(want / 10.0))))
    nu = max(4, int(round(want / (2.0 * nv))))
    ntri = 2 * nu * nv
    py, pz = profile(nv)
    block = max(1, (1 << 21) // nv)  # rows per block (~4M triangles)
    stl, obj = out.endswith(".stl"), out.endswith(".obj")
    j = np.arange(nv)
    jn = (j + 1) % nv
    with open(out, "wb") as f:
        if obj:
            f.write(b"# sokudo make-big-mesh gear ring\n")
            for i0 in range(0, nu, block):
                v = rows(nu, nv, i0, min(nu, i0 + block), py, pz).reshape(-1, 3)
                f.write("".join("v %.6f %.6f %.6f\n" % tuple(p) for p in v.tolist()).encode())
        elif stl:
            f.write(b"sokudo make-big-mesh gear ring".ljust(80, b" "))
            f.write(np.uint32(ntri).tobytes())
            rec = np.dtype([("n", "<f4", 3), ("v", "<f4", 9), ("attr", "<u2")])
        else:
            f.write(("ply\nformat binary_little_endian 1.0\ncomment sokudo make-big-mesh gear ring\n"
                     f"element vertex {nu * nv}\nproperty float x\nproperty float y\nproperty float z\n"
                     f"element face {ntri}\nproperty list uchar int vertex_indices\nend_header\n").encode())
            for i0 in range(0, nu, block):
                f.write(rows(nu, nv, i0, min(nu, i0 + block), py, pz).tobytes())
            face = np.dtype([("n", "u1"), ("v", "<i4", 3)], align=False)
        for i0 in range(0, nu, block):
            i1 = min(nu, i0 + block)
            k = i1 - i0
            if stl:
                v = rows(nu, nv, i0, i1 + 1, py, pz)  # one extra row closes the cells
                a, b = v[:-1][:, j], v[1:][:, j]
                c, d = v[1:][:, jn], v[:-1][:, jn]
                tris = np.stack([np.stack([a, b, c], axis=2), np.stack([a, c, d], axis=2)], axis=2)
                tris = tris.reshape(-1, 9)  # row, column, (two triangles) -> facet
                e1 = tris[:, 3:6] - tris[:, 0:3]
                e2 = tris[:, 6:9] - tris[:, 0:3]
                n = np.cross(e1, e2)
                n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
                r = np.zeros(len(tris), rec)
                r["n"] = n
                r["v"] = tris
                f.write(r.tobytes())
            else:
                i = np.arange(i0, i1)[:, None]
                ia, ib = i * nv, ((i + 1) % nu) * nv
                va, vb, vc, vd = ia + j, ib + j, ib + jn, ia + jn
                idx = np.stack([np.stack([va, vb, vc], axis=-1), np.stack([va, vc, vd], axis=-1)], axis=2).reshape(-1, 3)
                if obj:
                    f.write("".join("f %d %d %d\n" % tuple(t) for t in (idx + 1).tolist()).encode())
                    continue
                r = np.zeros(len(idx), face)
                r["n"] = 3
                r["v"] = idx
                f.write(r.tobytes())
    print(f"wrote {out}: {nu} x {nv} grid, {nu * nv} vertices, {ntri} triangles")


if __name__ == "__main__":
    main()
