"""What a byte-identical final mesh costs: open3d's Poisson single-threaded (the package's setting) against
its default thread pool, on the same fused mesh, alternating, in one run. Prints medians, their ratio, and
whether each setting repeats byte for byte. Prints figures; asserts nothing.

    python bench/poisson_threads.py RUN_DIR/mesh_stage2.ply [--depth 9] [--repeats 3]
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np

from text2room._o3d import o3d
from text2room.exports.formats import read_ply
from text2room.method.surface import vertex_normals


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh")
    ap.add_argument("--depth", type=int, default=9)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    mesh = read_ply(args.mesh)
    normals = vertex_normals(mesh)
    ok = np.linalg.norm(normals, axis=1) > 0
    times, digests = {-1: [], 1: []}, {-1: set(), 1: set()}
    for _ in range(args.repeats):
        for n_threads in (-1, 1):
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(mesh.vertices[ok].astype(np.float64)))
            pcd.normals = o3d.utility.Vector3dVector(normals[ok])
            t0 = time.perf_counter()
            with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
                out, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
                    pcd, depth=args.depth, linear_fit=False, n_threads=n_threads)
            times[n_threads].append(time.perf_counter() - t0)
            digests[n_threads].add(hashlib.sha256(np.asarray(out.vertices).tobytes()
                                                  + np.asarray(out.triangles).tobytes()).hexdigest())
    print(f"{ok.sum():,} points, depth {args.depth}, {args.repeats} repeats each")
    for n_threads, name in ((-1, "all threads"), (1, "one thread")):
        print(f"  {name:<12} median {np.median(times[n_threads]):6.1f} s   distinct outputs: {len(digests[n_threads])}")
    print(f"  ratio one/all: {np.median(times[1]) / np.median(times[-1]):.2f}")


if __name__ == "__main__":
    main()
