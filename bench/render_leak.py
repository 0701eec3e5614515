"""Render leak check: RSS and GL object counts over many frames of changing vertices (flat = pass).

The frames come from the default rig's Deformer (every muscle and the jaw moving, so the renderer
redraws only the moving part of the skin, render/split.py); `--wobble` moves every vertex instead.

Also prints our per-frame cost next to plain pyrender's (OffscreenRenderer, static mesh, default
flags) measured in the same run, as a ratio, and the default per-vertex lighting next to the same
BRDF per pixel (Renderer(lighting="pixel"), the shading of the earlier lean shader): before/after.

    .venv/bin/python bench/render_leak.py [--frames 10000] [--size 512] [--resolution 30000] [--gl egl] [--wobble]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fas_control.render.gl import choose_platform  # noqa: E402


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def wobble(face, frame: int) -> np.ndarray:
    """A cheap, always-different deformation (a travelling bulge along z)."""
    v = face.vertices
    phase = 0.05 * frame
    return v + np.column_stack([np.zeros(len(v)), np.zeros(len(v)),
                                0.15 * np.sin(phase + v[:, 0]) * np.cos(0.7 * phase + v[:, 1])])


def time_per_frame(render, frames: int) -> float:
    render(0)
    start = time.perf_counter()
    for frame in range(frames):
        render(frame)
    return (time.perf_counter() - start) / frames * 1000


def speed(face, size: int, frames: int) -> None:
    """ms/frame: ours (normals + upload + draw + readback) vs plain pyrender drawing a static mesh,
    and our default per-vertex lighting vs per-pixel lighting (same BRDF, same run)."""
    import pyrender
    import trimesh

    from fas_control.render import Renderer

    with Renderer(face, size, size) as ours:
        ours_ms = time_per_frame(lambda k: ours.render(wobble(face, k)), frames)
        info = f"{ours.platform} / {ours.gl_renderer}"
    with Renderer(face, size, size, lighting="pixel") as per_pixel:
        pixel_ms = time_per_frame(lambda k: per_pixel.render(wobble(face, k)), frames)
    scene = pyrender.Scene(bg_color=(0.3, 0.3, 0.3, 1.0))
    scene.add(pyrender.Mesh.from_trimesh(trimesh.Trimesh(face.vertices, face.faces, process=False)))
    camera_pose = ours.face_scene.layout.camera_pose
    scene.add(pyrender.PerspectiveCamera(yfov=ours.face_scene.layout.y_fov), pose=camera_pose)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=camera_pose)
    plain = pyrender.OffscreenRenderer(size, size)
    plain_ms = time_per_frame(lambda k: plain.render(scene), frames)
    plain.delete()
    print(f"speed ({info}, {len(face.vertices)} vertices, {size}x{size}, {frames} frames):")
    print(f"  plain pyrender, static mesh : {plain_ms:7.2f} ms/frame ({1000 / plain_ms:5.1f} fps)")
    print(f"  ours, per-pixel lighting    : {pixel_ms:7.2f} ms/frame ({1000 / pixel_ms:5.1f} fps)")
    print(f"  fas_control.render, moving  : {ours_ms:7.2f} ms/frame ({1000 / ours_ms:5.1f} fps)")
    print(f"  ratio per-pixel / ours      : {pixel_ms / ours_ms:7.2f}x")
    print(f"  ratio plain / ours          : {plain_ms / ours_ms:7.2f}x")


def rig_poses(face, rig):
    """(pose(frame) -> vertices, movable vertices): every muscle and the jaw moving, a new
    activation each frame, through the rig's Deformer (the renderer's moving/static cut in use)."""
    from fas_control.model import Deformer
    from fas_control.render.split import movable_vertices

    deformer = Deformer(face, rig)
    names = deformer.muscle_names

    def pose(frame):
        a = 0.5 + 0.45 * np.sin(0.05 * frame + np.arange(len(names)))
        return deformer.deform_vector(a, 1.0 + np.sin(0.03 * frame))

    return pose, movable_vertices(deformer)


def leak(face, size: int, frames: int, every: int, pose=None, moving=None) -> bool:
    """Render `frames` frames (`pose(frame)`, default wobble: every vertex moves); print RSS and GL
    counts every `every`; True if all stayed flat."""
    from fas_control.render import Renderer

    pose = pose or (lambda frame: wobble(face, frame))
    with Renderer(face, size, size, moving=moving) as renderer:
        renderer.render(pose(0))
        for frame in range(1, min(200, frames)):  # let allocators settle before the baseline
            renderer.render(pose(frame))
        base_counts, base_rss = renderer.gl_object_counts(), rss_mib()
        cut = renderer.split_share
        print(f"leak check: {frames} frames at {size}x{size}, {len(face.vertices)} vertices, "
              f"{'whole skin' if cut is None else f'{cut:.2f} of the skin'} drawn per frame")
        print(f"  frame {200:6d}: rss {base_rss:8.1f} MiB  {base_counts}")
        worst_rss, counts_flat = 0.0, True
        start = time.perf_counter()
        for frame in range(200, frames):
            renderer.render(pose(frame))
            if (frame + 1) % every == 0 or frame == frames - 1:
                counts, rss = renderer.gl_object_counts(), rss_mib()
                worst_rss = max(worst_rss, rss - base_rss)
                counts_flat &= counts == base_counts
                print(f"  frame {frame + 1:6d}: rss {rss:8.1f} MiB  {counts}"
                      f"  ({(time.perf_counter() - start) / (frame - 199) * 1000:.1f} ms/frame)")
    rss_flat = worst_rss < 16.0
    print(f"  GL objects flat: {counts_flat}; RSS growth {worst_rss:.1f} MiB (limit 16): "
          f"{'PASS' if counts_flat and rss_flat else 'FAIL'}")
    return counts_flat and rss_flat


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--every", type=int, default=1000, help="report interval in frames")
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--resolution", type=int, default=None, help="default-face vertex count")
    parser.add_argument("--speed-frames", type=int, default=60, help="0 skips the speed comparison")
    parser.add_argument("--gl", default=None, help="egl or osmesa (default: auto)")
    parser.add_argument("--wobble", action="store_true",
                        help="every vertex moving (the whole skin redrawn) instead of the rig's poses")
    args = parser.parse_args()
    choose_platform(args.gl)
    from fas_control.model import load_face

    face, rig = load_face("default", resolution=args.resolution)
    if args.speed_frames:
        speed(face, args.size, args.speed_frames)
    pose, moving = (None, None) if args.wobble else rig_poses(face, rig)
    return 0 if leak(face, args.size, args.frames, args.every, pose, moving) else 1


if __name__ == "__main__":
    sys.exit(main())
