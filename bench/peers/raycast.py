#!/usr/bin/env python3
"""First-hit ray casting, treadmap (parry3d BVH + f64 refinement) vs Open3D's RaycastingScene,
on the same 2M-triangle torus and the same 1M rays, in one run.

The mesh is `common.torus_grid(1000, 1000)` (major 400, minor 140 mm); the rays start on the
torus of minor radius 110, between grid lines, along its normals, so every ray hits at 30 mm.
treadmap's side is the criterion bench `raycast_torus_2M_triangles` in
`crates/treadmap/benches/bake.rs`, which builds the identical mesh and rays; this script runs
it and reads its medians. Usage: python3 bench/peers/raycast.py [--repeats 7] [--skip-cargo]
"""

import argparse
import json
import subprocess

import numpy as np

from common import ROOT, machine, median_time, torus_grid

CRITERION = ROOT / "target" / "criterion" / "raycast_torus_2M_triangles"


def rays():
    n = 1000
    t = 2 * np.pi * (np.arange(n) + 0.5) / n
    p = -0.44 * np.pi + 0.88 * np.pi * (np.arange(n) + 0.5) / n
    t, p = np.meshgrid(t, p, indexing="ij")
    r = 400.0 + 110.0 * np.cos(p)
    origin = np.stack([r * np.cos(t), r * np.sin(t), 110.0 * np.sin(p)], -1).reshape(-1, 3)
    direction = np.stack([np.cos(p) * np.cos(t), np.cos(p) * np.sin(t), np.sin(p)], -1).reshape(-1, 3)
    return np.concatenate([origin, direction], 1).astype(np.float32)


def criterion_median_ms(name):
    with open(CRITERION / name / "new" / "estimates.json") as f:
        return json.load(f)["median"]["point_estimate"] / 1e6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--skip-cargo", action="store_true", help="reuse the last criterion results")
    args = ap.parse_args()
    import open3d as o3d

    if not args.skip_cargo:
        subprocess.run(
            ["cargo", "bench", "-p", "treadmap", "--bench", "bake", "--", "raycast"],
            cwd=ROOT,
            check=True,
        )
    ours_build = criterion_median_ms("build_bvh")
    ours_cast = criterion_median_ms("first_hits_1M_rays")

    xyz, tris = torus_grid(1000, 1000)
    ray_array = rays()
    print(f"mesh: {len(xyz):,} vertices, {len(tris):,} triangles; rays: {len(ray_array):,}")
    print(f"machine: {machine()}; open3d {o3d.__version__}")
    vertices = o3d.core.Tensor(xyz.astype(np.float32))
    triangles = o3d.core.Tensor(tris.astype(np.uint32))
    ray_tensor = o3d.core.Tensor(ray_array)

    def build_and_first_cast():
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(vertices, triangles)
        return scene, scene.cast_rays(ray_tensor)

    # Open3D builds its BVH lazily on the first cast: time "add + first cast" and then
    # casts on the built scene.
    t_build_cast, _ = median_time(build_and_first_cast, args.repeats)
    scene, result = build_and_first_cast()
    t_hit = result["t_hit"].numpy()
    assert np.all(np.abs(t_hit - 30.0) < 0.1), "Open3D disagrees on the hits"
    t_cast, _ = median_time(lambda: scene.cast_rays(ray_tensor), args.repeats)

    print(f"treadmap build BVH:           median {ours_build:8.0f} ms")
    print(f"treadmap first hits (1M):     median {ours_cast:8.0f} ms")
    print(f"open3d add + first cast:      median {t_build_cast * 1000:8.0f} ms")
    print(f"open3d cast on built scene:   median {t_cast * 1000:8.0f} ms")
    print(f"ratio open3d / treadmap, cast only:      {t_cast * 1000 / ours_cast:.2f}x")
    print(
        "ratio open3d / treadmap, build + cast:   "
        f"{t_build_cast * 1000 / (ours_build + ours_cast):.2f}x"
    )


if __name__ == "__main__":
    main()
