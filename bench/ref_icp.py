#!/usr/bin/python3
"""Same-run reference for bench/bench_icp.c: Open3D's registration_icp (point-to-point or
point-to-plane) on the points the bench wrote, one thread, the same iteration count as ours.

usage: ref_icp.py DIR MODE ITERATIONS    (MODE 0 point-to-point, 1 point-to-plane)
DIR holds moving.f64, fixed.f64, normals.f64 (n x 3 little-endian doubles).
Prints one line: seconds (median of 5 runs, registration only) and the 16 entries of the
transform (moving -> fixed, row major)."""
import os, sys, time
os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np
import open3d as o3d

d, mode, iters = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
mv = np.fromfile(os.path.join(d, "moving.f64"), dtype="<f8").reshape(-1, 3)
fx = np.fromfile(os.path.join(d, "fixed.f64"), dtype="<f8").reshape(-1, 3)
nf = np.fromfile(os.path.join(d, "normals.f64"), dtype="<f8").reshape(-1, 3)
src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(mv))
dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(fx))
dst.normals = o3d.utility.Vector3dVector(nf)
est = (o3d.pipelines.registration.TransformationEstimationPointToPlane() if mode
       else o3d.pipelines.registration.TransformationEstimationPointToPoint())
# every pair kept (ours: max_dist 0), no early stop: exactly ITERATIONS iterations
crit = o3d.pipelines.registration.ICPConvergenceCriteria(relative_fitness=0.0, relative_rmse=0.0, max_iteration=iters)
big = 1e9
ts, res = [], None
for _ in range(5):
    t0 = time.perf_counter()
    res = o3d.pipelines.registration.registration_icp(src, dst, big, np.eye(4), est, crit)
    ts.append(time.perf_counter() - t0)
ts.sort()
print("%.6f %s" % (ts[len(ts) // 2], " ".join("%.17g" % v for v in np.asarray(res.transformation).ravel())))
