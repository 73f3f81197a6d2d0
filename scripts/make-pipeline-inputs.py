#!/usr/bin/python3
"""Small inputs for the pipelines in pipelines/, written the way real tools write them (h5py for
DXchange HDF5, nibabel for NIfTI, binary STL by the format's definition). Debian's python3.

  make-pipeline-inputs.py --out DIR dxchange --dims X,Y,Z [--name scan.h5]
  make-pipeline-inputs.py --out DIR nifti4d  --dims X,Y,Z,T [--name bold.nii.gz]
  make-pipeline-inputs.py --out DIR stl-assembly [--parts N]
"""
import argparse
import os
import struct

import numpy as np


def phantom(nx, ny, nz, rng):
    """A CT-like cylinder with denser spheres in air, plus noise; z, y, x order."""
    z, y, x = np.meshgrid(np.linspace(-1, 1, nz), np.linspace(-1, 1, ny), np.linspace(-1, 1, nx), indexing="ij")
    v = np.full((nz, ny, nx), 200.0)
    v[x * x + y * y < 0.7] = 1200.0
    for cx, cy, cz, r in [(0.3, 0.2, 0.1, 0.25), (-0.35, -0.1, -0.3, 0.2), (0.0, -0.4, 0.4, 0.15)]:
        v[(x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2 < r * r] = 3000.0
    v += rng.normal(0, 40, v.shape)
    return v


def dxchange(out, dims, name):
    import h5py
    nx, ny, nz = dims
    rng = np.random.default_rng(1)
    data = np.clip(phantom(nx, ny, nz, rng), 0, 65535).astype(np.uint16)
    path = os.path.join(out, name)
    with h5py.File(path, "w") as f:
        ex = f.create_group("exchange")
        ex.create_dataset("data", data=data, chunks=(min(16, nz), ny, nx), compression="gzip")
        ex.create_dataset("data_white", data=np.full((2, ny, nx), 4000, np.uint16))
        ex.create_dataset("data_dark", data=np.full((2, ny, nx), 100, np.uint16))
        ex.create_dataset("theta", data=np.linspace(0, 180, nz, dtype=np.float32))
        f.create_dataset("implements", data=np.bytes_("exchange"))
        meas = f.create_group("measurement/instrument/detector")
        meas.create_dataset("pixel_size_x", data=np.float32(0.65))
    print(f"wrote {path}: DXchange /exchange/data u16 {nx}x{ny}x{nz}")


def nifti4d(out, dims, name):
    import nibabel as nib
    nx, ny, nz, nt = dims
    rng = np.random.default_rng(2)
    base = phantom(nx, ny, nz, rng).transpose(2, 1, 0)  # nibabel: x fastest in memory via order F
    series = np.empty((nx, ny, nz, nt), np.float32)
    for t in range(nt):
        series[..., t] = base * (1 + 0.02 * np.sin(t / 2.0)) + rng.normal(0, 10, base.shape)
    img = nib.Nifti1Image(np.clip(series / 2, -32768, 32767).astype(np.int16), np.diag([3.0, 3.0, 3.5, 1.0]))
    img.header.set_xyzt_units("mm", "sec")
    img.header["pixdim"][4] = 2.0  # TR
    img.header.set_slope_inter(2.0, 0.0)
    path = os.path.join(out, name)
    nib.save(img, path)
    print(f"wrote {path}: NIfTI-1 int16 {nx}x{ny}x{nz}, {nt} time steps, TR 2 s")


def write_stl(path, tris, name):
    with open(path, "wb") as f:
        f.write(name.encode()[:80].ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for a, b, c in tris:
            n = np.cross(b - a, c - a)
            n = n / (np.linalg.norm(n) or 1)
            f.write(struct.pack("<12fH", *n, *a, *b, *c, 0))


def box(lo, hi):
    lo, hi = np.array(lo, float), np.array(hi, float)
    c = [np.array([hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]]) for i in range(8)]
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return [t for q in quads for t in ((c[q[0]], c[q[1]], c[q[2]]), (c[q[0]], c[q[2]], c[q[3]]))]


def cylinder(r, h, z0, n=48, teeth=0):
    tris = []
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rad = [r * (1.15 if teeth and (i // 2) % 2 == 0 else 1.0) for i in range(n)]
    pts = [(np.array([rad[i] * np.cos(a), rad[i] * np.sin(a), z0]), np.array([rad[i] * np.cos(a), rad[i] * np.sin(a), z0 + h])) for i, a in enumerate(ang)]
    bc, tc = np.array([0, 0, z0]), np.array([0, 0, z0 + h])
    for i in range(n):
        (b0, t0), (b1, t1) = pts[i], pts[(i + 1) % n]
        tris += [(b0, b1, t1), (b0, t1, t0), (bc, b1, b0), (tc, t0, t1)]
    return tris


def stl_assembly(out, parts):
    shapes = [("base_plate", box((-40, -30, 0), (40, 30, 6))),
              ("shaft", cylinder(5, 40, 6)),
              ("gear", cylinder(18, 8, 20, n=96, teeth=1)),
              ("bracket", box((25, -20, 6), (35, 20, 30)))]
    for name, tris in shapes[:parts]:
        path = os.path.join(out, name + ".stl")
        write_stl(path, tris, name)
        print(f"wrote {path}: binary STL, {len(tris)} triangles")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("kind", choices=["dxchange", "nifti4d", "stl-assembly"])
    ap.add_argument("--dims", default="")
    ap.add_argument("--name", default=None)
    ap.add_argument("--parts", type=int, default=4)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    dims = [int(x) for x in a.dims.split(",")] if a.dims else []
    if a.kind == "dxchange":
        dxchange(a.out, dims or [96, 80, 70], a.name or "scan.h5")
    elif a.kind == "nifti4d":
        nifti4d(a.out, dims or [40, 48, 30, 8], a.name or "bold.nii.gz")
    else:
        stl_assembly(a.out, a.parts)


if __name__ == "__main__":
    main()
