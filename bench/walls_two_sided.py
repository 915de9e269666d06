"""Two-sided error at the lug walls of a synthetic case (SPEC §7's shell wall criterion).

    treadmap compare --estimate EST.ply --measured CASE/outer_truth.ply --align none --json a.json --out to_truth.ply
    treadmap compare --estimate CASE/outer_truth.ply --measured EST.ply --align none --json b.json --out to_estimate.ply
    python3 bench/walls_two_sided.py to_truth.ply to_estimate.ply [--covered MM | --inside]

Estimate -> truth distances at the estimate's vertices whose nearest truth vertex is a wall
(`surface_class` 2), and truth -> estimate distances at the truth's wall vertices, pooled.

With `--covered MM`, truth -> estimate only at the truth's wall vertices whose chart position
(u, v) lies within MM of an estimate vertex's: a truth wall over a hole in the camera's cloud
has no estimate to be near (holes stay holes), and its distance to the nearest surface beyond
the hole's rim says nothing about the estimate.

With `--inside`, truth -> estimate only at the truth's wall vertices whose (u, v) lies inside a
face of the estimate's mesh laid out in the chart plane: where the estimate claims surface.
`--covered MM` still counts the truth's walls up to MM beyond a hole's rim, and where a hole's
rim runs along a lug those walls are measured against the surface beyond the rim. Both need the
two meshes' u on the same turn of the tyre (true of `synth` cases, whose u starts at the first
tag). Needs numpy, scipy and plyfile (pip).

`--inside` first takes each truth vertex's (u, v) into the estimate's chart: by the two charts'
local difference (the truth's (u, v) at the nearest truth vertex to each estimate vertex, less
the estimate's own, the median over the estimate's nearest vertices in its chart), read at the
estimate vertices nearest the truth vertex. A map baked with `--neutral-offset` measures its
arc lengths on the neutral surface, so its chart is not the generator's: on the suv at 2.5 mm,
u by about 12 mm at the contact (the neutral circumference is longer) and v by up to ~1.7 mm at
the shoulders. Without this, truth walls over the camera's holes read as inside (a false
9.58 mm maximum at suv plate:40; 2.32 mm with it). Without an offset the difference is the
estimate's own error (median 0.2 mm there) and the figures are as before within rounding.
"""
import sys

import numpy as np
from plyfile import PlyData
from scipy.spatial import cKDTree

WALL = 2
# Faces whose centroids are nearest in (u, v) tried for each truth vertex: the estimate's faces
# are 0.5-1.5 mm across, so the face holding a vertex is among the nearest few.
CANDIDATE_FACES = 16
# Slack of the point-in-triangle test (barycentric units), for vertices on a shared edge.
INSIDE_SLACK = 1e-3
# Estimate vertices, nearest in the estimate's chart, whose chart differences give the median
# at each (the nearest truth vertex is up to half a truth mesh edge off: the median of a few
# dozen takes that out and keeps the difference's slow change over the tread).
CHART_NEIGHBOURS = 32
# Estimate vertices, nearest in space, whose chart differences a truth vertex takes the mean of.
SPACE_NEIGHBOURS = 8


def xyz(vertices):
    return np.c_[vertices["x"], vertices["y"], vertices["z"]]


def uv(vertices):
    return np.c_[vertices["u"], vertices["v"]]


def inside_faces(points, corners, faces):
    """Whether each 2D point lies inside one of the triangles `corners[faces]`."""
    a, b, c = (corners[faces[:, k]] for k in range(3))
    _, candidates = cKDTree((a + b + c) / 3).query(points, k=CANDIDATE_FACES)
    inside = np.zeros(len(points), bool)
    for f in candidates.T:
        e1, e2, p = b[f] - a[f], c[f] - a[f], points - a[f]
        det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (p[:, 0] * e2[:, 1] - e2[:, 0] * p[:, 1]) / det
            t = (e1[:, 0] * p[:, 1] - p[:, 0] * e1[:, 1]) / det
        inside |= (det != 0) & (s >= -INSIDE_SLACK) & (t >= -INSIDE_SLACK) & (s + t <= 1 + INSIDE_SLACK)
    return inside


def chart_difference(estimate, truth):
    """Per estimate vertex: the truth's chart less the estimate's there, (du, dv) in mm."""
    _, nearest = cKDTree(xyz(truth)).query(xyz(estimate))
    difference = uv(truth)[nearest] - uv(estimate)
    _, near = cKDTree(uv(estimate)).query(uv(estimate), k=CHART_NEIGHBOURS)
    return np.median(difference[near], axis=1)


def in_estimate_chart(points, points_uv, estimate, difference):
    """The (u, v) of truth vertices at `points` taken into the estimate's chart."""
    _, near = cKDTree(xyz(estimate)).query(points, k=SPACE_NEIGHBOURS)
    return points_uv - difference[near].mean(axis=1)


def main(to_truth_path, to_estimate_path, covered_mm=None, inside=False):
    to_truth_ply = PlyData.read(to_truth_path)
    to_truth = to_truth_ply["vertex"]
    to_estimate = PlyData.read(to_estimate_path)["vertex"]
    wall = np.asarray(to_estimate["surface_class"]) == WALL
    measured_wall = wall.copy()
    if covered_mm is not None:
        gap, _ = cKDTree(uv(to_truth)).query(uv(to_estimate))
        measured_wall &= gap <= covered_mm
    if inside:
        faces = np.vstack(to_truth_ply["face"]["vertex_indices"])
        difference = chart_difference(to_truth, to_estimate)
        walls_uv = in_estimate_chart(
            xyz(to_estimate)[wall], uv(to_estimate)[wall], to_truth, difference
        )
        measured_wall[wall] = inside_faces(walls_uv, uv(to_truth), faces)
        shift = np.hypot(difference[:, 0], difference[:, 1])
        print(
            f"charts: truth less estimate, |(du, dv)| median {np.median(shift):.3f} mm, "
            f"p99 {np.percentile(shift, 99):.3f}, max {shift.max():.3f}"
        )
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
    inside = False
    if len(args) == 4 and args[2] == "--covered":
        covered = float(args[3])
        args = args[:2]
    elif len(args) == 3 and args[2] == "--inside":
        inside = True
        args = args[:2]
    if len(args) != 2:
        sys.exit(__doc__)
    main(args[0], args[1], covered, inside)
