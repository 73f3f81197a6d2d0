#!/usr/bin/env python3
"""Independent reference for sokudo's mesh round trip.

mesh_reference.py SOURCE EXTRACTED.ply
  Parses SOURCE (OBJ, PLY ascii/binary, .ply.gz, STL ascii/binary) with its own small numpy
  parsers, drops zero-area triangles (cross product exactly zero in float64: this covers repeated
  vertices, which welding produces from coincident STL corners), and checks that the triangles of
  EXTRACTED.ply (a sokudo extract) are exactly that multiset of position triples, each once, up to
  a cyclic rotation of its corners (winding kept). Faces with more than 3 corners are not
  triangulated here: the extracted triangles left after matching every source triangle must use
  only the polygons' corner positions, number at most sum(n - 2), and add up to the polygons'
  (vector) areas. Prints one JSON line; exit 0 when everything matches.
"""
import gzip
import json
import re
import struct
import sys

import numpy as np


def open_bytes(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:2] == b"\x1f\x8b":
        data = gzip.decompress(data)
    return data


PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
             "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
             "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def parse_ply(data):
    end = data.index(b"end_header") + len(b"end_header")
    while data[end:end + 1] in (b"\r", b"\n"):
        end += 1
        if data[end - 1:end] == b"\n":
            break
    header = data[:end].decode("ascii").splitlines()
    fmt = None
    elements = []
    for line in header:
        t = line.split()
        if not t:
            continue
        if t[0] == "format":
            fmt = t[1]
        elif t[0] == "element":
            elements.append((t[1], int(t[2]), []))
        elif t[0] == "property":
            if t[1] == "list":
                elements[-1][2].append((t[4], "list", PLY_TYPES[t[2]], PLY_TYPES[t[3]]))
            else:
                elements[-1][2].append((t[2], "scalar", PLY_TYPES[t[1]], None))
    body = data[end:]
    verts = None
    faces = []
    if fmt == "ascii":
        lines = iter(body.decode("ascii").splitlines())
        for name, count, props in elements:
            rows = []
            for _ in range(count):
                tok = next(lines).split()
                vals, k = {}, 0
                for pname, kind, t1, _ in props:
                    if kind == "list":
                        n = int(tok[k]); k += 1
                        vals[pname] = [int(float(x)) for x in tok[k:k + n]]; k += n
                    else:
                        vals[pname] = float(tok[k]); k += 1
                rows.append(vals)
            if name == "vertex":
                verts = np.array([[r["x"], r["y"], r["z"]] for r in rows], dtype=np.float32)
            elif name == "face":
                key = "vertex_indices" if any(p[0] == "vertex_indices" for p in props) else "vertex_index"
                faces = [r[key] for r in rows]
    else:
        e = "<" if fmt == "binary_little_endian" else ">"
        off = 0
        for name, count, props in elements:
            if all(p[1] == "scalar" for p in props):
                dt = np.dtype([(p[0], e + p[2]) for p in props])
                arr = np.frombuffer(body, dtype=dt, count=count, offset=off)
                off += dt.itemsize * count
                if name == "vertex":
                    verts = np.stack([arr["x"], arr["y"], arr["z"]], axis=1).astype(np.float32)
                continue
            out = []
            for _ in range(count):
                vals = {}
                for pname, kind, t1, t2 in props:
                    if kind == "list":
                        n = int(np.frombuffer(body, dtype=e + t1, count=1, offset=off)[0]); off += np.dtype(t1).itemsize
                        vals[pname] = np.frombuffer(body, dtype=e + t2, count=n, offset=off).astype(np.int64).tolist()
                        off += np.dtype(t2).itemsize * n
                    else:
                        off += np.dtype(t1).itemsize
                out.append(vals)
            if name == "face":
                key = "vertex_indices" if any(p[0] == "vertex_indices" for p in props) else "vertex_index"
                faces = [r[key] for r in out]
    return verts, faces


def parse_obj(data):
    verts, faces = [], []
    for line in data.decode("utf-8", "replace").splitlines():
        t = line.split()
        if not t:
            continue
        if t[0] == "v":
            verts.append([float(x) for x in t[1:4]])
        elif t[0] == "f":
            f = []
            for c in t[1:]:
                k = int(c.split("/")[0])
                f.append(k - 1 if k > 0 else len(verts) + k)
            faces.append(f)
    return np.array(verts, dtype=np.float32), faces


def parse_stl(data):
    if len(data) >= 84:
        n = struct.unpack("<I", data[80:84])[0]
        if len(data) == 84 + 50 * n:
            dt = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
            arr = np.frombuffer(data, dtype=dt, count=n, offset=84)
            return arr["v"].reshape(-1, 3).astype(np.float32), None
    nums = re.findall(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", data)
    return np.array([[float(a), float(b), float(c)] for a, b, c in nums], dtype=np.float32), None


def load(path):
    data = open_bytes(path)
    low = path.lower()
    if data[:3] == b"ply":
        v, f = parse_ply(data)
    elif low.endswith(".stl") or data[:5] == b"solid" and b"facet" in data[:1000]:
        v, f = parse_stl(data)
        return v.reshape(-1, 3, 3), []
    else:
        v, f = parse_obj(data)
    tris = [x for x in f if len(x) == 3]
    polys = [v[np.array(x)] for x in f if len(x) > 3]
    t = v[np.array(tris, dtype=np.int64)] if tris else np.zeros((0, 3, 3), np.float32)
    return t, polys


def nonzero(t):
    a = t.astype(np.float64)
    c = np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0])
    return np.any(c != 0, axis=1)


def canonical(t):
    """Rotate each triangle so its lexicographically smallest corner comes first; sort rows."""
    t = np.ascontiguousarray(t.astype(np.float32))
    key = t.view(np.uint32) ^ np.uint32(0)  # compare bit patterns after -0 -> +0
    t = np.where(t == 0, np.float32(0), t)
    out = t.copy()
    # smallest corner index per triangle, lexicographic on (x, y, z)
    c = [t[:, k] for k in range(3)]
    def less(a, b):
        return (a[:, 0] < b[:, 0]) | ((a[:, 0] == b[:, 0]) & ((a[:, 1] < b[:, 1]) | ((a[:, 1] == b[:, 1]) & (a[:, 2] < b[:, 2]))))
    first = np.zeros(len(t), dtype=np.int64)
    best = c[0].copy()
    for k in (1, 2):
        m = less(c[k], best)
        best[m] = c[k][m]
        first[m] = k
    for k in range(3):
        out[:, k] = t[np.arange(len(t)), (first + k) % 3]
    flat = out.reshape(len(out), 9)
    order = np.lexsort(flat.T[::-1])
    del key
    return flat[order]


def main():
    src, ext = sys.argv[1], sys.argv[2]
    tris, polys = load(src)
    keep = nonzero(tris) if len(tris) else np.zeros(0, bool)
    ref = canonical(tris[keep]) if len(tris) else np.zeros((0, 9), np.float32)
    ev, ef = parse_ply(open_bytes(ext))
    et = ev[np.array(ef, dtype=np.int64)] if ef else np.zeros((0, 3, 3), np.float32)
    got = canonical(et)
    res = {"source": src, "source_triangles": int(len(tris)), "kept": int(keep.sum()), "polygons": len(polys),
           "extracted": int(len(got))}
    if not polys:
        ok = got.shape == ref.shape and np.array_equal(got, ref)
        if not ok and got.shape == ref.shape:
            res["first_difference"] = int(np.argmax(np.any(got != ref, axis=1)))
        res["ok"] = bool(ok)
    else:
        # Multiset difference: every source triangle once, the rest come from polygons.
        gl = [tuple(r) for r in got]
        from collections import Counter
        cnt = Counter(gl)
        missing = 0
        for r in ref:
            k = tuple(r)
            if cnt[k] > 0:
                cnt[k] -= 1
            else:
                missing += 1
        rest = np.array([k for k, n in cnt.items() for _ in range(n)], dtype=np.float64).reshape(-1, 3, 3)
        corners = set(tuple(p) for poly in polys for p in poly.astype(np.float32).tolist())
        foreign = sum(1 for tri in rest.astype(np.float32).tolist() for p in tri if tuple(p) not in corners)
        budget = sum(len(p) - 2 for p in polys)
        vec = np.cross(rest[:, 1] - rest[:, 0], rest[:, 2] - rest[:, 0]).sum(axis=0) / 2 if len(rest) else np.zeros(3)
        area = np.linalg.norm(np.cross(rest[:, 1] - rest[:, 0], rest[:, 2] - rest[:, 0]), axis=1).sum() / 2 if len(rest) else 0.0
        pvec, parea = np.zeros(3), 0.0
        for p in polys:
            q = p.astype(np.float64)
            newell = np.zeros(3)
            for i in range(len(q)):
                a, b = q[i], q[(i + 1) % len(q)]
                newell += np.cross(a, b)
            pvec += newell / 2
            parea += np.linalg.norm(newell) / 2
        res.update({"missing": missing, "polygon_triangles": int(len(rest)), "budget": budget, "foreign_corners": foreign,
                    "area": float(area), "polygon_area": float(parea), "vector_area_error": float(np.linalg.norm(vec - pvec))})
        tol = 1e-6 * max(parea, 1e-30)
        res["ok"] = bool(missing == 0 and foreign == 0 and len(rest) <= budget and abs(area - parea) <= tol and
                         np.linalg.norm(vec - pvec) <= tol)
    print(json.dumps(res))
    sys.exit(0 if res["ok"] else 1)


if __name__ == "__main__":
    main()
