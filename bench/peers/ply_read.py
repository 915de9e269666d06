#!/usr/bin/env python3
"""Binary PLY read, treadmap vs Open3D, on the same 1M-vertex / 2M-face file in one run.

treadmap is timed as a whole process (`treadmap info --json FILE`: start-up, read, bounds,
print), Open3D in-process (`read_triangle_mesh` only), so the comparison is tilted towards
Open3D. Usage: python3 bench/peers/ply_read.py [--repeats 7]
"""

import argparse
import subprocess
import tempfile
from pathlib import Path

from common import ensure_binary, machine, median_time, torus_grid, write_binary_ply


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    binary = ensure_binary()
    import open3d as o3d

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tyre_1M.ply"
        xyz, tris = torus_grid(1000, 1000)
        write_binary_ply(path, xyz, tris)
        print(f"file: {len(xyz):,} vertices, {len(tris):,} faces, {path.stat().st_size / 2**20:.1f} MiB")
        print(f"machine: {machine()}; open3d {o3d.__version__}")

        def ours():
            subprocess.run([binary, "info", "--json", path], check=True, capture_output=True)

        def theirs():
            mesh = o3d.io.read_triangle_mesh(str(path))
            assert len(mesh.triangles) == len(tris)

        ours()  # warm the page cache for both
        t_ours, _ = median_time(ours, args.repeats)
        t_theirs, _ = median_time(theirs, args.repeats)
        print(f"treadmap info (whole process): median {t_ours * 1000:.0f} ms")
        print(f"open3d read_triangle_mesh:     median {t_theirs * 1000:.0f} ms")
        print(f"ratio open3d / treadmap: {t_theirs / t_ours:.2f}x")


if __name__ == "__main__":
    main()
