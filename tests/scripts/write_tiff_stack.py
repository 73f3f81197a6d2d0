#!/usr/bin/env python3
"""Writes TIFF slices with Pillow (PIL, backed by libtiff) and, with --ref, the voxels as raw
bytes in host byte order, x fastest, z slowest: the reference sokudo's extracted output must
equal. With --tile-with-imagemagick, ImageMagick's `convert` rewrites every slice as 16x16
tiles (Pillow writes strips only); with --one-strip-with-imagemagick it rewrites every slice as one
deflate strip.

  write_tiff_stack.py OUT --shape Z,Y,X --dtype u1|u2|>u2|i4|f4
      [--mode dir|multipage] [--names slice_{}.tif] [--compression raw|tiff_deflate|tiff_lzw|packbits]
      [--ref REF.raw] [--seed N] [--odd-slice Z:W,H] [--rgb] [--print-strip K]
      [--tile-with-imagemagick | --one-strip-with-imagemagick]
--print-strip K prints "offset size" of the first strip of page K of a multipage file (tifffile).
mode dir writes OUT/<name> per slice (names unpadded: slice_2 sorts before slice_10 only in
natural order); multipage writes one file OUT with a page per slice.
"""
import argparse
import os
import subprocess

import numpy as np
from PIL import Image


def slice_image(a):
    if a.dtype.str == ">u2":
        return Image.frombytes("I;16B", (a.shape[1], a.shape[0]), a.tobytes())
    return Image.fromarray(a)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--shape", required=True)
    p.add_argument("--dtype", default="u2")
    p.add_argument("--mode", default="dir")
    p.add_argument("--names", default="slice_{}.tif")
    p.add_argument("--compression", default="raw")
    p.add_argument("--ref")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--odd-slice", default="")
    p.add_argument("--rgb", action="store_true")
    p.add_argument("--tile-with-imagemagick", action="store_true")
    p.add_argument("--one-strip-with-imagemagick", action="store_true")
    p.add_argument("--print-strip", type=int)
    a = p.parse_args()
    z, y, x = (int(s) for s in a.shape.split(","))
    dt = np.dtype(a.dtype)
    rng = np.random.default_rng(a.seed)
    if dt.kind == "f":
        vol = rng.normal(0, 1000, size=(z, y, x)).astype(dt)
    else:
        info = np.iinfo(dt)
        vol = rng.integers(info.min, info.max, size=(z, y, x), endpoint=True, dtype=dt.newbyteorder("=")).astype(dt)
    images = [slice_image(vol[k]) for k in range(z)]
    if a.odd_slice:
        k, wh = a.odd_slice.split(":")
        w, h = (int(s) for s in wh.split(","))
        images[int(k)] = slice_image(np.zeros((h, w), dtype=dt))
    if a.rgb:
        images = [Image.fromarray(np.zeros((y, x, 3), dtype=np.uint8), "RGB") for _ in range(z)]
    kw = {} if a.compression == "raw" else {"compression": a.compression}
    if a.mode == "multipage":
        images[0].save(a.out, save_all=True, append_images=images[1:], **kw)
    else:
        os.makedirs(a.out, exist_ok=True)
        for k, im in enumerate(images):
            path = os.path.join(a.out, a.names.format(k))
            im.save(path, **kw)
            if a.tile_with_imagemagick:
                subprocess.run(["convert", path, "-define", "tiff:tile-geometry=16x16", path], check=True)
            if a.one_strip_with_imagemagick:
                subprocess.run(["convert", path, "-define", f"tiff:rows-per-strip={y}", "-compress", "Zip", path],
                               check=True)
    if a.ref:
        vol.astype(dt.newbyteorder("=")).tofile(a.ref)
    if a.print_strip is not None:
        import tifffile
        with tifffile.TiffFile(a.out) as t:
            page = t.pages[a.print_strip]
            print(page.dataoffsets[0], page.databytecounts[0])


if __name__ == "__main__":
    main()
