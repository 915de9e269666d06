"""Two-sided error at the lug walls of a synthetic case (SPEC §7's shell wall criterion).

    treadmap compare --estimate EST.ply --measured CASE/outer_truth.ply --align none --json a.json --out to_truth.ply
    treadmap compare --estimate CASE/outer_truth.ply --measured EST.ply --align none --json b.json --out to_estimate.ply
    python3 bench/walls_two_sided.py to_truth.ply to_estimate.ply [--covered MM]

Estimate -> truth distances at the estimate's vertices whose nearest truth vertex is a wall
(`surface_class` 2), and truth -> estimate distances at the truth's wall vertices, pooled.

With `--covered MM`, truth -> estimate only at the truth's wall vertices whose chart position
(u, v) lies within MM of an estimate vertex's: a truth wall over a hole in the camera's cloud
has no estimate to be near (holes stay holes), and its distance to the nearest surface beyond
the hole's rim says nothing about the estimate. Needs numpy, scipy and plyfile (pip).
"""
import sys

import numpy as np
from plyfile import PlyData
from scipy.spatial import cKDTree

WALL = 2


def xyz(vertices):
    return np.c_[vertices["x"], vertices["y"], vertices["z"]]


def uv(vertices):
    return np.c_[vertices["u"], vertices["v"]]


def main(to_truth_path, to_estimate_path, covered_mm=None):
    to_truth = PlyData.read(to_truth_path)["vertex"]
    to_estimate = PlyData.read(to_estimate_path)["vertex"]
    wall = np.asarray(to_estimate["surface_class"]) == WALL
    measured_wall = wall.copy()
    if covered_mm is not None:
        gap, _ = cKDTree(uv(to_truth)).query(uv(to_estimate))
        measured_wall &= gap <= covered_mm
    _, nearest = cKDTree(xyz(to_estimate)).query(xyz(to_truth))
    forward = np.asarray(to_truth["signed_distance_mm"], float)[wall[nearest]]
    backward = np.asarray(to_estimate["signed_distance_mm"], float)[measured_wall]
    e = np.abs(np.r_[forward, backward])
    e = e[np.isfinite(e)]
    print(
        f"walls two-sided: n={len(e)} rms={np.sqrt((e ** 2).mean()):.3f} "
        f"p99={np.percentile(e, 99):.2f} p99.9={np.percentile(e, 99.9):.2f} "
        f"max={e.max():.2f} >3mm={(e > 3).mean() * 100:.2f}%"
    )


if __name__ == "__main__":
    args = sys.argv[1:]
    covered = None
    if len(args) == 4 and args[2] == "--covered":
        covered = float(args[3])
        args = args[:2]
    if len(args) != 2:
        sys.exit(__doc__)
    main(args[0], args[1], covered)
