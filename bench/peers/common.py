"""Shared helpers for the side-by-side peer benchmarks: generated data, timing, the binary."""

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
BINARY = ROOT / "target" / "release" / "treadmap"


def ensure_binary():
    if not BINARY.exists():
        subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
    return BINARY


def torus_grid(n_around, n_across, major=400.0, minor=140.0):
    """A torus-like tyre surface: n_around x n_across vertices, 2 triangles per cell (periodic)."""
    theta = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    phi = np.linspace(-0.45 * np.pi, 0.45 * np.pi, n_across)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    r = major + minor * np.cos(p)
    xyz = np.stack([r * np.cos(t), r * np.sin(t), minor * np.sin(p)], axis=-1).reshape(-1, 3)
    i = np.arange(n_around)[:, None]
    j = np.arange(n_across - 1)[None, :]
    a = i * n_across + j
    b = ((i + 1) % n_around) * n_across + j
    tris = np.concatenate(
        [np.stack([a, b, a + 1], -1).reshape(-1, 3), np.stack([b, b + 1, a + 1], -1).reshape(-1, 3)]
    )
    return xyz, tris.astype(np.int32)


def write_binary_ply(path, xyz, tris):
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(xyz)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(tris)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    faces = np.empty(len(tris), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"] = 3
    faces["i"] = tris
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(xyz.astype("<f4").tobytes())
        f.write(faces.tobytes())


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def machine():
    cpu = "unknown cpu"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {sys.version.split()[0]}"
