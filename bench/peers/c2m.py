#!/usr/bin/env python3
"""Signed cloud-to-mesh distance and ICP, treadmap vs CloudCompare and Open3D, in one run.

Distances: 1M points within +-5 mm of a 2M-triangle tyre-sized torus grid.
  - treadmap: `treadmap compare --align none` as a whole process (read both PLYs, build the
    BVH and topology, 1M signed closest points, statistics, JSON);
  - CloudCompare: `CloudCompare -SILENT -O cloud -O mesh -C2M_DIST` as a whole process, and the
    time it reports for the distance computation itself ("[ComputeDistances] Time");
  - Open3D: `RaycastingScene.compute_distance` (Embree), in-process: scene build + query, and
    with reading the two files too.
ICP (unless --skip-icp): the same grid with chevron lugs (a plain torus slides onto itself),
an estimate sampled from it and moved by 1.5 deg / 6 mm; `treadmap compare --align icp` minus
`--align none` (whole processes) vs Open3D's point-to-plane `registration_icp` onto the mesh
vertices with their normals (in-process, KD-tree build included), on the same points, the same
10 mm cut-off and at most 50 iterations.

Usage: python3 bench/peers/c2m.py [--repeats 3] [--skip-icp] [--skip-distances]
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from common import ensure_binary, machine, median_time, torus_grid, write_binary_ply

MAJOR, MINOR = 400.0, 140.0
N_POINTS = 1_000_000


def torus_points(rng, n, lugs=False, theta_range=(0, 2 * np.pi)):
    """Points on the analytic torus (optionally lugged) and its normals there."""
    t = rng.uniform(*theta_range, n)
    p = rng.uniform(-0.44 * np.pi, 0.44 * np.pi, n)
    normal = np.stack([np.cos(p) * np.cos(t), np.cos(p) * np.sin(t), np.sin(p)], -1)
    centre = np.stack([MAJOR * np.cos(t), MAJOR * np.sin(t), np.zeros(n)], -1)
    h = lug_height(t, p) if lugs else np.zeros(n)
    return centre + normal * (MINOR + h)[:, None], normal


def lug_height(t, p):
    """Chevron lugs 10 mm high, 50 mm pitch, 4 mm drafted walls (as in the compare tests)."""
    x = t * (MAJOR + MINOR) + 0.7 * np.abs(p * MINOR)
    g = np.mod(x / 50.0, 1.0)
    inside = np.where(g < 0.45, np.minimum(g, 0.45 - g), -np.minimum(g - 0.45, 1.0 - g)) * 50.0
    return 10.0 * np.clip((inside + 2.0) / 4.0, 0.0, 1.0)


def lugged_grid(n_around, n_across):
    xyz, tris = torus_grid(n_around, n_across)
    theta = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    phi = np.linspace(-0.45 * np.pi, 0.45 * np.pi, n_across)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    t, p = t.reshape(-1), p.reshape(-1)
    normal = np.stack([np.cos(p) * np.cos(t), np.cos(p) * np.sin(t), np.sin(p)], -1)
    return xyz + normal * lug_height(t, p)[:, None], tris


def write_cloud(path, xyz):
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(xyz)}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(xyz.astype("<f4").tobytes())


def run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], check=True, capture_output=True, text=True, **kw)


def distances(tmp, repeats, binary, o3d):
    rng = np.random.default_rng(1)
    xyz, tris = torus_grid(1000, 1001)
    mesh_path, cloud_path = tmp / "mesh.ply", tmp / "cloud.ply"
    write_binary_ply(mesh_path, xyz, tris)
    surface, normal = torus_points(rng, N_POINTS)
    points = surface + normal * rng.uniform(-5, 5, N_POINTS)[:, None]
    write_cloud(cloud_path, points)
    print(f"distances: {len(points):,} points, mesh {len(xyz):,} vertices / {len(tris):,} triangles")

    ours_cmd = [binary, "compare", "--estimate", cloud_path, "--measured", mesh_path, "--json", tmp / "r.json",
                "--align", "none", "--max-dist", "20"]
    cc = shutil.which("CloudCompare")
    cc_env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    cc_cmd = [cc, "-SILENT", "-AUTO_SAVE", "OFF", "-O", cloud_path, "-O", mesh_path, "-C2M_DIST"]
    cc_compute = []

    def ours():
        run(ours_cmd)

    def cloudcompare():
        out = run(cc_cmd, env=cc_env).stdout
        m = re.search(r"\[ComputeDistances\] Time: ([0-9.]+) s", out)
        cc_compute.append(float(m.group(1)) if m else float("nan"))

    legacy = o3d.io.read_triangle_mesh(str(mesh_path))
    query = o3d.core.Tensor(points.astype(np.float32))

    def open3d_query():
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(legacy))
        return scene.compute_distance(query).numpy()

    def open3d_with_reading():
        mesh = o3d.io.read_triangle_mesh(str(mesh_path))
        cloud = np.asarray(o3d.io.read_point_cloud(str(cloud_path)).points, dtype=np.float32)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
        return scene.compute_distance(o3d.core.Tensor(cloud)).numpy()

    # Agreement first (one run each, with per-point output).
    run(ours_cmd + ["--out", tmp / "ours.ply"])
    ours_d = read_distance_field(tmp / "ours.ply")
    theirs = open3d_query()
    diff = np.abs(np.abs(ours_d) - theirs)
    print(f"agreement with Open3D (|treadmap| vs unsigned): max {np.nanmax(diff):.2e} mm, "
          f"{np.isnan(ours_d).sum()} points excluded by treadmap (closest point on the mesh rim)")
    if cc:
        run([cc, "-SILENT", "-AUTO_SAVE", "OFF", "-C_EXPORT_FMT", "ASC", "-PREC", "9", "-O", cloud_path, "-O",
             mesh_path, "-C2M_DIST", "-SAVE_CLOUDS", "FILE", tmp / "cc.asc"], env=cc_env)
        cc_d = np.loadtxt(tmp / "cc.asc", usecols=3)
        both = ~np.isnan(ours_d)
        print(f"agreement with CloudCompare (signed): max {np.max(np.abs(ours_d[both] - cc_d[both])):.2e} mm")

    ours()  # warm the page cache
    t_ours, _ = median_time(ours, repeats)
    rows = [("treadmap compare --align none (whole process)", t_ours)]
    if cc:
        t_cc, _ = median_time(cloudcompare, repeats)
        rows.append(("CloudCompare -C2M_DIST (whole process)", t_cc))
        rows.append(("CloudCompare C2M, its reported compute time", float(np.median(cc_compute))))
    else:
        print("CloudCompare not found: skipped")
    t_o3d, _ = median_time(open3d_query, repeats)
    t_o3d_read, _ = median_time(open3d_with_reading, repeats)
    rows.append(("Open3D RaycastingScene build + compute_distance", t_o3d))
    rows.append(("Open3D read both files + build + compute_distance", t_o3d_read))
    print_rows(rows, t_ours)


def read_distance_field(path):
    """signed_distance_mm of a treadmap --out PLY (binary little-endian, as treadmap writes it)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    sizes = {"float": "<f4", "double": "<f8", "uchar": "u1", "int": "<i4", "uint": "<u4"}
    fields, count, in_vertex = [], 0, False
    for line in header:
        words = line.split()
        if words[:2] == ["element", "vertex"]:
            count, in_vertex = int(words[2]), True
        elif words[:1] == ["element"]:
            in_vertex = False
        elif words[:1] == ["property"] and in_vertex:
            fields.append((words[2], sizes[words[1]]))
    vertices = np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=end)
    return vertices["signed_distance_mm"].astype(np.float64)


def icp(tmp, repeats, binary, o3d):
    rng = np.random.default_rng(2)
    xyz, tris = lugged_grid(1000, 1001)
    mesh_path, est_path = tmp / "lugged.ply", tmp / "estimate.ply"
    write_binary_ply(mesh_path, xyz, tris)
    n = 200_000
    # The bottom of the tyre, where an estimate would be.
    bottom, _ = torus_points(rng, n, lugs=True, theta_range=(1.5 * np.pi - 0.5, 1.5 * np.pi + 0.5))
    angle = np.radians(1.5)
    axis = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rotation = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    centre = bottom.mean(0)
    shift = np.array([3.0, -4.0, 3.0])
    moved = (bottom - centre) @ rotation.T + centre + shift
    estimate_from_measured = np.eye(4)
    estimate_from_measured[:3, :3] = rotation
    estimate_from_measured[:3, 3] = centre + shift - rotation @ centre

    def pose_error(measured_from_estimate):
        error = np.asarray(measured_from_estimate) @ estimate_from_measured
        angle = np.degrees(np.arccos(np.clip((np.trace(error[:3, :3]) - 1) / 2, -1, 1)))
        worst = np.max(np.linalg.norm(bottom @ error[:3, :3].T + error[:3, 3] - bottom, axis=1))
        return f"pose error {angle:.2e} deg, worst point {worst:.2e} mm"

    write_cloud(est_path, moved)
    print(f"\nicp: {len(moved):,} estimate points, lugged mesh {len(tris):,} triangles, 1.5 deg / 5.8 mm off")

    base = [binary, "compare", "--estimate", est_path, "--measured", mesh_path, "--json", tmp / "i.json",
            "--icp-max-points", str(len(moved)), "--icp-max-iterations", "50"]
    run(base)
    report = json.loads((tmp / "i.json").read_text())["icp"]
    print(f"treadmap icp: {report['iterations']} iterations, rms {report['rms_mm']:.4f} mm, "
          f"fitness {report['fitness']:.3f}, converged {report['converged']}, {pose_error(report['transform'])}")
    t_icp, _ = median_time(lambda: run(base), repeats)
    t_none, _ = median_time(lambda: run(base + ["--align", "none"]), repeats)

    legacy = o3d.io.read_triangle_mesh(str(mesh_path))
    legacy.compute_vertex_normals()
    target = o3d.geometry.PointCloud(legacy.vertices)
    target.normals = legacy.vertex_normals
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(moved))
    reg = o3d.pipelines.registration
    result = {}

    def open3d_icp():
        result["r"] = reg.registration_icp(
            source, target, 10.0, np.eye(4), reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(max_iteration=50))

    t_o3d, _ = median_time(open3d_icp, repeats)
    r = result["r"]
    print(f"open3d icp: fitness {r.fitness:.3f}, inlier rmse {r.inlier_rmse:.4f} mm (to mesh vertices), "
          f"{pose_error(r.transformation)}")
    print_rows([
        ("treadmap ICP (compare --align icp minus --align none)", t_icp - t_none),
        ("Open3D registration_icp point-to-plane (KD-tree build included)", t_o3d),
    ], t_icp - t_none)


def print_rows(rows, reference):
    for name, t in rows:
        print(f"  {name:<66} median {t * 1000:8.0f} ms   {t / reference:5.2f}x treadmap")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-icp", action="store_true")
    ap.add_argument("--skip-distances", action="store_true")
    args = ap.parse_args()
    binary = ensure_binary()
    import open3d as o3d

    print(f"machine: {machine()}; open3d {o3d.__version__}; "
          f"rayon threads {os.environ.get('RAYON_NUM_THREADS', 'all cores')}")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_distances:
            distances(Path(tmp), args.repeats, binary, o3d)
        if not args.skip_icp:
            icp(Path(tmp), args.repeats, binary, o3d)
    print(f"(whole run {time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
