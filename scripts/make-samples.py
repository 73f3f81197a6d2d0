#!/usr/bin/env python3
"""Writes the demo's sample inputs: a CT-like volume (raw u16) and a CAD-like part (binary STL).

  make-samples.py OUTDIR [N]     N: volume edge length (default 256)

The volume is a cylinder of "soft tissue" (~1000) holding a denser shell and rods ("bone",
~2500) in air (~0), with bounded noise, like a reconstructed micro-CT slice stack.
"""
import struct
import sys

import numpy as np


def ct_volume(n):
    rng = np.random.default_rng(7)
    z, y, x = np.mgrid[0:n, 0:n, 0:n].astype(np.float32)
    c = (n - 1) / 2.0
    r = np.sqrt((x - c) ** 2 + (y - c) ** 2)
    vol = np.zeros((n, n, n), np.float32)
    body = (r < 0.38 * n) & (z > 0.08 * n) & (z < 0.92 * n)
    vol[body] = 1000
    shell = body & (r > 0.33 * n)
    vol[shell] = 2500
    for k in range(6):
        a = k * np.pi / 3
        rx, ry = c + 0.18 * n * np.cos(a), c + 0.18 * n * np.sin(a)
        rod = body & ((x - rx) ** 2 + (y - ry) ** 2 < (0.03 * n) ** 2)
        vol[rod] = 2500 + 300 * k
    vol += rng.uniform(0, 40, vol.shape).astype(np.float32)
    return vol.astype(np.uint16)


def gear_stl(path, teeth=24, r0=20.0, r1=23.0, h=6.0, scale=1.0, centre=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0)):
    """A spur gear as a closed triangle mesh, written as binary STL: scaled, its axis (model z)
    turned onto `axis` and its centre moved to `centre`."""
    pts = []
    m = teeth * 4
    for i in range(m):
        a = 2 * np.pi * i / m
        rr = r1 if (i % 4) in (1, 2) else r0
        pts.append((rr * np.cos(a), rr * np.sin(a)))
    tris = []
    for i in range(m):
        (x0, y0), (x1, y1) = pts[i], pts[(i + 1) % m]
        for zlo, zhi in ((0.0, h),):
            tris.append(((x0, y0, zlo), (x1, y1, zlo), (x1, y1, zhi)))
            tris.append(((x0, y0, zlo), (x1, y1, zhi), (x0, y0, zhi)))
        tris.append(((0, 0, h), (x0, y0, h), (x1, y1, h)))
        tris.append(((0, 0, 0), (x1, y1, 0), (x0, y0, 0)))
    w = np.array(axis, dtype=float) / np.linalg.norm(axis)
    u = np.cross(w, [0.0, 0.0, 1.0] if abs(w[2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    frame = np.stack([u, np.cross(w, u), w], axis=1)  # model x, y, z -> world
    place = lambda p: tuple(frame @ (np.array(p) - [0, 0, h / 2]) * scale + np.array(centre))
    tris = [tuple(place(p) for p in t) for t in tris]
    with open(path, "wb") as f:
        f.write(b"sokudo sample gear".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            a, b, c = (np.array(p) for p in t)
            nrm = np.cross(b - a, c - a)
            nrm = nrm / (np.linalg.norm(nrm) or 1)
            f.write(struct.pack("<12fH", *nrm, *a, *b, *c, 0))


if __name__ == "__main__":
    out = sys.argv[1]
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 256
    ct_volume(n).tofile(f"{out}/ct_{n}.raw")
    # In the air beside the cylinder, on the side the player's iso view looks from, its face
    # turned to that view: the demo picture shows the gear's flat face and sharp edges by the CT.
    gear_stl(f"{out}/gear.stl", scale=n / 256 * 1.6, centre=(0.84 * n, 0.84 * n, 0.6 * n), axis=(1, 1, 0.4))
    print(f"{out}/ct_{n}.raw ({n}x{n}x{n} u16), {out}/gear.stl")
