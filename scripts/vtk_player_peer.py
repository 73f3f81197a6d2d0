#!/usr/bin/python3
"""The player's peer: VTK 9.1's CPU fixed-point ray caster rendering what `sokudo-play --headless`
renders, at the same geometry, for scripts/bench-vtk-player. Not a test, and not used by one.

  vtk_player_peer.py RAW X,Y,Z DTYPE SPACING_X,Y,Z LO:HI --size WxH --frames N --orbit DEG
                     [--view +y] [--step 1] [--threads 2] [--out last.png]

Prints one JSON line: first_frame_s (from BENCH_T0, the epoch time the caller took just before
starting this process, to the end of the first Render()), load_s (file read into VTK's image),
frame_s (every frame's Render() wall time), peak_rss_bytes.

Set up as a VTK user would for a fair comparison with sokudo-play's defaults:
  - vtkFixedPointVolumeRayCastMapper (what ParaView/VTK use without a GPU), automatic sample
    distance adjustment off, sample distance = --step voxels, image sample distance 1 (every
    pixel cast), trilinear interpolation, on --threads threads (vtkMultiThreader);
  - sokudo's "grey" preset over the window: colour ramps 0 -> 1 and opacity 0 -> 0.5 per voxel of
    distance (scalar opacity unit distance = one voxel), black background, no shading;
  - sokudo's camera: 30-degree vertical field of view, the volume's bounding sphere fitted, the
    same axis views and the same turntable orbit (yaw about the image's vertical axis), voxel i
    centred at (i + 0.5) * spacing as in sokudo's voxel space.
"""
import argparse
import json
import math
import os
import resource
import sys
import time

import numpy as np

T0 = float(os.environ.get("BENCH_T0", time.time()))

import vtk  # noqa: E402  (imported after T0: its import is part of the peer's start-up)
from vtk.util import numpy_support  # noqa: E402

VIEWS = {  # forward, right, down: as player/camera.cpp
    "+z": ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    "-z": ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
    "+x": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    "-x": ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    "+y": ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    "-y": ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
}


def rotate(v, axis, rad):  # Rodrigues, as player/camera.cpp
    v, axis = np.asarray(v, float), np.asarray(axis, float)
    return v * math.cos(rad) + np.cross(axis, v) * math.sin(rad) + axis * np.dot(axis, v) * (1 - math.cos(rad))


def load(a):
    dims = [int(v) for v in a.dims.split(",")]
    spacing = [float(v) for v in a.spacing.split(",")]
    vox = np.fromfile(a.raw, dtype=np.dtype(a.dtype).newbyteorder("<"))
    img = vtk.vtkImageData()
    img.SetDimensions(*dims)
    img.SetSpacing(*spacing)
    img.SetOrigin(*(0.5 * s for s in spacing))
    arr = numpy_support.numpy_to_vtk(vox, deep=False)
    img.GetPointData().SetScalars(arr)
    return img, dims, spacing, vox


def volume_actor(img, a, spacing):
    lo, hi = (float(v) for v in a.window.split(":"))
    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(img)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetSampleDistance(a.step * min(spacing))
    mapper.SetImageSampleDistance(1.0)
    mapper.SetNumberOfThreads(a.threads)
    color = vtk.vtkColorTransferFunction()
    color.AddRGBPoint(lo, 0, 0, 0)
    color.AddRGBPoint(hi, 1, 1, 1)
    opacity = vtk.vtkPiecewiseFunction()
    opacity.AddPoint(lo, 0)
    opacity.AddPoint(hi, 0.5)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(min(spacing))
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    vol = vtk.vtkVolume()
    vol.SetMapper(mapper)
    vol.SetProperty(prop)
    return vol


def place_camera(cam, dims, spacing, fwd, down):
    ext = np.array(dims, float) * np.array(spacing, float)
    target, radius = ext * 0.5, np.linalg.norm(ext) * 0.5
    dist = radius / math.sin(math.radians(15))
    cam.SetFocalPoint(*target)
    cam.SetPosition(*(target - np.asarray(fwd) * dist))
    cam.SetViewUp(*(-np.asarray(down)))
    cam.SetViewAngle(30)
    cam.SetClippingRange(max(dist - radius, 1e-3 * dist), dist + radius)


def main():
    p = argparse.ArgumentParser()
    for name in ("raw", "dims", "dtype", "spacing", "window"):
        p.add_argument(name)
    p.add_argument("--size", default="512x512")
    p.add_argument("--frames", type=int, default=10)
    p.add_argument("--orbit", type=float, default=10)
    p.add_argument("--view", default="+y", choices=sorted(VIEWS))
    p.add_argument("--step", type=float, default=1.0)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--out")
    a = p.parse_args()
    vtk.vtkMultiThreader.SetGlobalMaximumNumberOfThreads(a.threads)
    w, h = (int(v) for v in a.size.split("x"))

    t_load = time.time()
    img, dims, spacing, _keep = load(a)
    load_s = time.time() - t_load
    ren = vtk.vtkRenderer()
    ren.SetBackground(0, 0, 0)
    ren.AddVolume(volume_actor(img, a, spacing))
    win = vtk.vtkRenderWindow()
    win.SetSize(w, h)
    win.AddRenderer(ren)
    fwd, right, down = (np.array(v, float) for v in VIEWS[a.view])
    times, first = [], None
    for i in range(a.frames):
        place_camera(ren.GetActiveCamera(), dims, spacing, fwd, down)
        t = time.time()
        win.Render()
        times.append(time.time() - t)
        if first is None:
            first = time.time() - T0
        fwd = rotate(fwd, down, math.radians(a.orbit))
        right = rotate(right, down, math.radians(a.orbit))
    if a.out:
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(win)
        grab.ReadFrontBufferOff()
        grab.Update()
        png = vtk.vtkPNGWriter()
        png.SetFileName(a.out)
        png.SetInputConnection(grab.GetOutputPort())
        png.Write()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"first_frame_s": first, "load_s": load_s, "frame_s": times, "peak_rss_bytes": rss}))


if __name__ == "__main__":
    sys.exit(main())
