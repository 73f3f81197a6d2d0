#!/usr/bin/env bash
# Regenerates the seed corpora tests/fuzz/<target>/ (small valid files plus a few hostile ones).
# Needs a built `sokudo` (first argument, default build/tools/sokudo), Debian's python3 with
# h5py/nibabel/Pillow, zstd, gzip and vdb_tool. The committed seeds were made with it; fuzzing
# adds what it finds to its own working corpus (scripts/fuzz), not to these directories.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
sokudo=${1:-$root/build/tools/sokudo}
py=/usr/bin/python3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

seed() {  # seed TARGET NAME < bytes
  mkdir -p "$here/$1"
  cat >"$here/$1/$2"
}
prefix() {  # prefix HEXBYTE FILE: the byte, then the file
  printf "\\x$1"
  cat "$2"
}

# ---- archive: mode byte 1 (repair checksums) or 0 (as is), then a small archive
"$py" - "$tmp" <<'PY'
import sys, numpy as np
d = sys.argv[1]
np.fromfunction(lambda z, y, x: (x * 3 + y * 5 + z * 7) % 256, (20, 17, 16), dtype=np.int64).astype(np.uint8).tofile(d + "/grad.raw")
v = np.zeros((33, 33, 65), np.uint16); v[10:30, 5:20, 20:60] = 1000 + np.arange(40); v.tofile(d + "/blocks.raw")
np.linspace(-1, 1, 8 * 8 * 8 * 2, dtype=np.float32).tofile(d + "/f32x2.raw")
PY
"$sokudo" volume "$tmp/grad.raw" --dims 16,17,20 --dtype u8 -q -o "$tmp/grad.sok"
"$sokudo" volume "$tmp/grad.raw" --dims 16,17,20 --dtype u8 --codec none -q -o "$tmp/grad_raw.sok"
"$sokudo" volume "$tmp/blocks.raw" --dims 65,33,33 --dtype u16 -q -o "$tmp/blocks.sok"
"$sokudo" volume "$tmp/f32x2.raw" --dims 8,8,8,2 --dtype f32 -q -o "$tmp/f32x2.sok"
"$sokudo" volume "$tmp/blocks.raw" --dims 65,33,33 --dtype u16 --empty-below 0 --directory paged -q -o "$tmp/paged.sok"
for a in grad grad_raw blocks f32x2 paged; do
  prefix 01 "$tmp/$a.sok" | seed archive "$a-repair.bin"
done
prefix 00 "$tmp/grad.sok" | seed archive grad-asis.bin

# ---- brick_decode: byte 0 = codec (bit 0) | log2 element size << 1, then the payload
head -c 65536 /dev/zero | tr '\0' '\7' >"$tmp/b8"
"$py" -c "import numpy as np; (np.arange(65536) % 251).astype(np.uint16).tofile('$tmp/b16')"
zstd -q -1 -c "$tmp/b8" >"$tmp/b8.zst"
zstd -q -3 -c "$tmp/b16" >"$tmp/b16.zst"
prefix 01 "$tmp/b8.zst" | seed brick_decode zstd-u8.bin
prefix 03 "$tmp/b16.zst" | seed brick_decode zstd-u16.bin
head -c 300 "$tmp/b16.zst" | prefix 03 /dev/stdin | seed brick_decode zstd-truncated.bin
printf '\x01\x28\xb5\x2f\xfd\xe0\x00\x00\x00\x00\x01\x00\x00\x00\x01\x00\x00' | seed brick_decode zstd-claims-4gib.bin
head -c 1000 "$tmp/b8" | prefix 00 /dev/stdin | seed brick_decode raw-short.bin

# ---- raw: u16 x y z t, u8 shift, u8 dtype, u8 flags, u16 offset, then the file
"$py" - "$here" <<'PY'
import os, struct, sys
here = sys.argv[1]
os.makedirs(here + "/raw", exist_ok=True)
def w(name, x, y, z, t, shift, dtype, flags, offset, body):
    open(f"{here}/raw/{name}", "wb").write(struct.pack("<HHHHBBBH", x, y, z, t, shift, dtype, flags, offset) + body)
w("u8-4x4x4.bin", 4, 4, 4, 1, 0, 1, 0, 0, bytes(range(64)))
w("u16-be-offset.bin", 3, 2, 2, 2, 0, 3, 1, 5, bytes(5) + bytes(range(48)))
w("f32-2x2x2.bin", 2, 2, 2, 1, 0, 10, 0, 0, struct.pack("<8f", *range(8)))
w("shifted-absurd.bin", 1, 1, 1, 1, 40, 11, 0, 0, bytes(64))
w("short-file.bin", 8, 8, 8, 1, 0, 4, 0, 0, bytes(100))
PY

# ---- nifti, hdf5, tiff: valid files from nibabel / h5py / Pillow plus the hostile set
"$py" "$root/tests/scripts/write_hostile_inputs.py" "$tmp/h" >/dev/null
for f in nifti_ok.nii nifti2_ok.nii nifti_dims_absurd.nii nifti_datatype_complex.nii nifti2_dims_overflow.nii; do
  seed nifti "$f" <"$tmp/h/$f"
done
gzip -9 -c "$tmp/h/nifti_ok.nii" | seed nifti nifti_ok.nii.gz
"$py" - "$tmp" <<'PY'
import sys, numpy as np, nibabel as nib
d = sys.argv[1]
img = nib.Nifti1Image(np.arange(3 * 4 * 2 * 2, dtype=np.float32).reshape(3, 4, 2, 2), np.diag([0.5, 0.5, 2, 1]))
img.header.set_slope_inter(2.0, -1.0)
img.header.set_xyzt_units("mm", "sec")
nib.save(img, d + "/nifti_4d_f32.nii")
be = nib.Nifti1Image(np.arange(24, dtype=">i2").reshape(2, 3, 4), np.eye(4))
nib.save(be, d + "/nifti_be.nii")
PY
seed nifti nifti_4d_f32.nii <"$tmp/nifti_4d_f32.nii"
seed nifti nifti_be.nii <"$tmp/nifti_be.nii"
for f in hdf5_ok.h5 hdf5_zero_extent.h5 hdf5_compound.h5 hdf5_2d_only.h5; do
  seed hdf5 "$f" <"$tmp/h/$f"
done
"$py" - "$tmp" <<'PY'
import sys, numpy as np, h5py
d = sys.argv[1]
with h5py.File(d + "/plain.h5", "w") as f:
    f.create_dataset("volume", data=np.arange(2 * 3 * 4, dtype=np.float32).reshape(2, 3, 4))
PY
seed hdf5 plain.h5 <"$tmp/plain.h5"
# chunked, through the direct chunk path's own decoders (formats/io/hdf5_filters.cpp)
for spec in "gzip_shuffle:--gzip 1 --shuffle --fletcher32" "lz4:--lz4 --lz4-block 64" \
  "bitshuffle_lz4:--bitshuffle lz4 --bitshuffle-block 16" "bitshuffle:--bitshuffle none" "zstd:--zstd 1"; do
  name=${spec%%:*}
  # shellcheck disable=SC2086  # the filter flags are words
  "$py" "$root/tests/scripts/write_hdf5_volume.py" "$tmp/$name.h5" --shape 6,5,7 --dtype u2 --chunks 4,4,4 ${spec#*:}
  seed hdf5 "chunks_$name.h5" <"$tmp/$name.h5"
done
for f in tiff_ok_000.tif tiff_other_type.tif tiff_garbage.tif tiff_ifd_loop.tif; do
  seed tiff "$f" <"$tmp/h/$f"
done
"$py" - "$tmp" <<'PY'
import sys, numpy as np
from PIL import Image
d = sys.argv[1]
pages = [Image.fromarray((np.arange(12 * 10).reshape(12, 10) + 40 * z).astype(np.uint8)) for z in range(3)]
pages[0].save(d + "/multipage.tif", save_all=True, append_images=pages[1:])
Image.fromarray(np.linspace(0, 1, 64, dtype=np.float32).reshape(8, 8)).save(d + "/f32.tif")
Image.fromarray(np.arange(64, dtype=np.uint16).reshape(8, 8)).save(d + "/lzw.tif", compression="tiff_lzw")
PY
for f in multipage.tif f32.tif lzw.tif; do seed tiff "$f" <"$tmp/$f"; done

# ---- tiff_stack: byte k-1 (k files), u32 lengths of all but the last, then the files
"$py" - "$tmp/h" "$here" <<'PY'
import os, struct, sys
h, here = sys.argv[1], sys.argv[2]
os.makedirs(here + "/tiff_stack", exist_ok=True)
def stack(name, files):
    parts = [open(os.path.join(h, f), "rb").read() for f in files]
    head = bytes([len(parts) - 1]) + b"".join(struct.pack("<I", len(p)) for p in parts[:-1])
    open(f"{here}/tiff_stack/{name}", "wb").write(head + b"".join(parts))
stack("three-slices.bin", ["tiff_ok_000.tif", "tiff_ok_001.tif", "tiff_ok_002.tif"])
stack("mismatched-size.bin", ["tiff_ok_000.tif", "tiff_other_size.tif", "tiff_ok_002.tif"])
stack("mismatched-type.bin", ["tiff_ok_000.tif", "tiff_other_type.tif"])
PY

# ---- vdb: tiny level set and fog volume from vdb_tool
vdb_tool -sphere dim=8 -write codec=zip "$tmp/sphere_ls.vdb" >/dev/null
vdb_tool -sphere dim=8 -ls2fog -write codec=zip "$tmp/sphere_fog.vdb" >/dev/null
vdb_tool -sphere dim=6 -write codec=none "$tmp/sphere_raw.vdb" >/dev/null
for f in sphere_ls.vdb sphere_fog.vdb sphere_raw.vdb; do seed vdb "$f" <"$tmp/$f"; done
# The spheres above have empty trees (no voxel within the band at that resolution); these have
# one root child, a 32^3 and a 16^3 node and eight leaves, with zip, blosc + half floats and
# active-mask compression alone.
c='center=(1.5,1.5,1.5)'
vdb_tool -sphere voxel=0.2 width=2 "$c" -write codec=zip "$tmp/tree_ls_zip.vdb" >/dev/null
vdb_tool -sphere voxel=0.2 width=2 "$c" -ls2fog -write codec=blosc bits=16 "$tmp/tree_fog_blosc_half.vdb" >/dev/null
vdb_tool -sphere voxel=0.2 width=2 "$c" -ls2fog -write codec=active "$tmp/tree_fog_active.vdb" >/dev/null
for f in tree_ls_zip.vdb tree_fog_blosc_half.vdb tree_fog_active.vdb; do seed vdb "$f" <"$tmp/$f"; done

# ---- obj, ply, stl: small valid files of every flavour the readers take, plus hostile ones
"$py" - "$here" <<'PY'
# Seeds for the obj / ply / stl fuzz targets: small valid files of every flavour the readers
# take, plus hostile ones (index out of range, NaN, counts that lie).
import gzip, os, struct, sys
here = sys.argv[1]
def w(target, name, data):
    os.makedirs(f"{here}/{target}", exist_ok=True)
    open(f"{here}/{target}/{name}", "wb").write(data if isinstance(data, bytes) else data.encode())

# ---- OBJ
w("obj", "quad_tri.obj", "# quad and triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nf 1 2 3 4\nf 1 2 5\n")
w("obj", "slash_forms_groups.obj",
  "o thing\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n"
  "g a\nf 1/1/1 2/2/1 3/3/1\ng b\nusemtl m\nf -4//1 -2//1 -1//1\ns off\nf 1/1 3/3 4/1\n")
w("obj", "concave_pentagon.obj", "v 0 0 0\nv 2 0 0\nv 2 2 0\nv 1 0.5 0\nv 0 2 0\nf 1 2 3 4 5\n")
w("obj", "continuation_crlf.obj", "v 0 0 0\r\nv 1 0 0\r\nv 0 1 \\\r\n 0\r\nf 1 2 3")
w("obj", "index_out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
w("obj", "index_zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
w("obj", "nan_vertex.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
w("obj", "huge_negative_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4000000000\n")

# ---- PLY
head = ("ply\nformat {fmt} 1.0\ncomment seed\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 2\n"
        "property uchar flags\nproperty list uchar uint vertex_indices\nelement edge 1\nproperty int a\nproperty int b\nend_header\n")
verts = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 0.5, 1)]
faces = [[0, 1, 2, 3], [0, 1, 4]]
def ply_bin(big):
    e = ">" if big else "<"
    s = head.format(fmt="binary_big_endian" if big else "binary_little_endian").encode()
    for v in verts:
        s += struct.pack(e + "fffBfff", *v, 200, 0, 0, 1)
    for f in faces:
        s += struct.pack(e + "BB" + "I" * len(f), 7, len(f), *f)
    return s + struct.pack(e + "ii", 0, 1)
ascii_body = "".join(f"{v[0]} {v[1]} {v[2]} 200 0 0 1\n" for v in verts) + "7 4 0 1 2 3\n7 3 0 1 4\n0 1\n"
w("ply", "ascii.ply", head.format(fmt="ascii") + ascii_body)
w("ply", "binary_le.ply", ply_bin(False))
w("ply", "binary_be.ply", ply_bin(True))
w("ply", "binary_le.ply.gz", gzip.compress(ply_bin(False), 9))
w("ply", "double_short_list.ply",
  b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
  b"element face 1\nproperty list ushort int vertex_indices\nend_header\n" +
  struct.pack("<9d", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<H3i", 3, 0, 1, 2))
w("ply", "bad_index.ply", head.format(fmt="ascii") + ascii_body.replace("7 3 0 1 4", "7 3 0 1 9"))
w("ply", "truncated.ply", ply_bin(False)[:-30])
w("ply", "count_absurd.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
  "property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + "\0" * 40)
w("ply", "nonfinite.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
  "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n")

# ---- STL
def stl_bin(tris, count=None):
    s = b"binary seed".ljust(80, b" ") + struct.pack("<I", len(tris) if count is None else count)
    for t in tris:
        s += struct.pack("<12fH", 0, 0, 1, *t[0], *t[1], *t[2], 0)
    return s
tris = [((0, 0, 0), (1, 0, 0), (0, 1, 0)), ((1, 0, 0), (1, 1, 0), (0, 1, 0)), ((0, 0, 0), (0, 1, 0), (0, 0, 1))]
w("stl", "binary.stl", stl_bin(tris))
w("stl", "binary_count_too_large.stl", stl_bin(tris, 1000))
w("stl", "binary_count_too_small.stl", stl_bin(tris, 2))
w("stl", "binary_nan.stl", stl_bin([((0, 0, 0), (float("nan"), 0, 0), (0, 1, 0))]))
def stl_ascii(solids):
    s = ""
    for name, ts in solids:
        s += f"solid {name}\n"
        for t in ts:
            s += "  facet normal 0 0 1\n    outer loop\n" + "".join(f"      vertex {p[0]} {p[1]} {p[2]}\n" for p in t) + "    endloop\n  endfacet\n"
        s += f"endsolid {name}\n"
    return s
w("stl", "ascii.stl", stl_ascii([("one", tris)]))
w("stl", "ascii_two_solids.stl", stl_ascii([("a", tris[:1]), ("b", tris[1:])]))
w("stl", "ascii_solid_header_binary_body.stl", b"solid but binary".ljust(80, b" ") + stl_bin(tris)[80:])
w("stl", "ascii_truncated.stl", stl_ascii([("one", tris)])[:150])
PY

# ---- mesh_tables: mode byte (as for archive), then a small mesh archive (parts, pages, meshlets)
"$py" - "$tmp" <<'PY'
import sys
d = sys.argv[1]
lines = []
for part in range(2):
    lines.append(f"g part{part}")
    for y in range(7):
        for x in range(7):
            lines.append(f"v {x} {y} {part * 2 + (x * y) % 3}")
    base = part * 49
    for y in range(6):
        for x in range(6):
            a = base + y * 7 + x + 1
            lines.append(f"f {a} {a + 1} {a + 8} {a + 7}")
open(d + "/grid.obj", "w").write("\n".join(lines) + "\n")
PY
"$sokudo" mesh "$tmp/grid.obj" -q --max-vertices 16 --max-triangles 16 -o "$tmp/grid.sok"
"$sokudo" mesh "$tmp/grid.obj" -q --max-vertices 16 --max-triangles 16 --codec none --positions q16 --normals oct16 -o "$tmp/grid_q16.sok"
"$sokudo" mesh "$here/stl/ascii_two_solids.stl" -q -o "$tmp/solids.sok"
for a in grid grid_q16 solids; do
  prefix 01 "$tmp/$a.sok" | seed mesh_tables "$a-repair.bin"
done
prefix 00 "$tmp/grid.sok" | seed mesh_tables grid-asis.bin
prefix 03 "$tmp/grid_q16.sok" | seed mesh_tables grid_q16-repair-size.bin

/usr/bin/python3 "$here/make_zarr_seeds.py"

du -sh "$here"
