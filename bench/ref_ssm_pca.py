#!/usr/bin/python3
"""numpy reference for bench_ssm_pca: Gram matrix + symmetric eigen-solver of the same matrix.

usage: ref_ssm_pca.py MATRIX.f64 K D [REPEATS]
       ref_ssm_pca.py route ALIGNED.f64 K D [REPEATS]   (numpy Gram route + sklearn PCA; route-nosk: no sklearn)
       ref_ssm_pca.py gpa RAW.f64 K D [REPEATS]          (numpy similarity GPA)
MATRIX.f64 holds the K x D centred, aligned data (little-endian float64, row-major), written
by build/bench_ssm_pca; ALIGNED.f64 the aligned (uncentred) shapes, RAW.f64 the input shapes.
Prints one line per quantity, "name value", seconds as the best of REPEATS runs (process CPU
time); peak bytes of numpy allocations per stage (tracemalloc, in a separate untimed run).
Run it single-threaded: OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1.
"""
import sys
import time

import numpy as np


def blas_library():
    try:
        with open("/proc/self/maps") as f:
            libs = {line.split()[-1] for line in f if "blas" in line.lower() or "lapack" in line.lower()}
        return ",".join(sorted(l for l in libs if l.startswith("/"))) or "unknown"
    except OSError:
        return "unknown"


def gram_route(x):
    """what ssm_pca_ws does, the numpy way: mean, centre, X X^T, eigh, modes X^T V / sqrt(mu)"""
    t = [time.process_time()]
    mean = x.mean(axis=0)
    xc = x - mean
    t.append(time.process_time())
    g = xc @ xc.T
    t.append(time.process_time())
    w, v = np.linalg.eigh(g)
    w, v = w[::-1][: x.shape[0] - 1], v[:, ::-1][:, : x.shape[0] - 1]
    t.append(time.process_time())
    modes = (xc.T @ (v / np.sqrt(np.maximum(w, 1e-300)))).T
    t.append(time.process_time())
    return [t[i + 1] - t[i] for i in range(4)], w, modes


def peak_of(f):
    import tracemalloc
    tracemalloc.start()
    f()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def route(path, k, d, reps, sk=True):
    x = np.fromfile(path, dtype="<f8").reshape(k, d)
    best = [float("inf")] * 4
    tot = float("inf")
    for _ in range(reps):
        st, w, modes = gram_route(x)
        del modes
        best = [min(a, b) for a, b in zip(best, st)]
        tot = min(tot, sum(st))
    print("numpy_version", np.__version__)
    print("blas", blas_library())
    for n, v in zip(("mean", "gram", "eigh", "modes"), best):
        print("route_%s_seconds %.6f" % (n, v))
    print("route_seconds %.6f" % tot)
    print("route_top_eigenvalue %.17g" % w[0])
    print("route_peak_bytes %d" % peak_of(lambda: gram_route(x)))
    if not sk:
        print("sklearn skipped")
        return 0
    try:
        import sklearn
        from sklearn.decomposition import PCA
    except ImportError:
        print("sklearn none")
        return 0
    print("sklearn", sklearn.__version__)
    bs = float("inf")
    for _ in range(max(1, reps - 2)):
        t0 = time.process_time()
        p = PCA(svd_solver="full").fit(x)
        bs = min(bs, time.process_time() - t0)
    print("sklearn_seconds %.6f" % bs)
    print("sklearn_top_variance %.17g" % p.explained_variance_[0])
    if reps > 1:
        print("sklearn_peak_bytes %d" % peak_of(lambda: PCA(svd_solver="full").fit(x)))
    return 0


def gpa(x, tol=1e-10, iters=100):
    """similarity GPA as ssm_gpa: Umeyama per shape, mean rescaled to the mean RMS radius"""
    k, d = x.shape
    p = x.reshape(k, d // 3, 3)
    c = p - p.mean(axis=1, keepdims=True)
    radius = np.sqrt((c * c).sum(axis=(1, 2)) / (d // 3)).mean()
    mean = c[0].copy()
    mean *= radius / np.sqrt((mean * mean).sum() / (d // 3))
    out = np.empty_like(c)
    for _ in range(iters):
        for i in range(k):
            a = mean.T @ c[i]
            u, s, vt = np.linalg.svd(a)
            sg = np.ones(3)
            if np.linalg.det(u) * np.linalg.det(vt) < 0:
                sg[2] = -1
            r = (u * sg) @ vt
            sc = (s * sg).sum() / (c[i] * c[i]).sum()
            out[i] = sc * c[i] @ r.T
        new = out.mean(axis=0)
        new *= radius / np.sqrt((new * new).sum() / (d // 3))
        dm = np.sqrt(((new - mean) ** 2).sum())
        mean = new
        if dm <= tol * np.sqrt((mean * mean).sum()):
            break
    gpa.iterations = _ + 1
    return out, mean


def gpa_main(path, k, d, reps):
    x = np.fromfile(path, dtype="<f8").reshape(k, d)
    best = float("inf")
    for _ in range(reps):
        t0 = time.process_time()
        gpa(x)
        best = min(best, time.process_time() - t0)
    print("gpa_seconds %.6f" % best)
    print("gpa_iterations %d" % gpa.iterations)
    print("gpa_peak_bytes %d" % peak_of(lambda: gpa(x)))
    return 0


def main():
    if sys.argv[1] in ("route", "route-nosk", "gpa"):
        a = (sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]) if len(sys.argv) > 5 else 3)
        if sys.argv[1] == "gpa":
            return gpa_main(*a)
        return route(*a, sk=sys.argv[1] == "route")
    path, k, d = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    reps = int(sys.argv[4]) if len(sys.argv) > 4 else 3
    x = np.fromfile(path, dtype="<f8")
    if x.size != k * d:
        print("error size", x.size, k * d)
        return 1
    x = x.reshape(k, d)
    best_g = best_e = best_t = float("inf")
    for _ in range(reps):
        t0 = time.process_time()
        g = x @ x.T
        t1 = time.process_time()
        w, v = np.linalg.eigh(g)
        t2 = time.process_time()
        best_g = min(best_g, t1 - t0)
        best_e = min(best_e, t2 - t1)
        best_t = min(best_t, t2 - t0)
    print("numpy_version", np.__version__)
    print("blas", blas_library())
    print("gram_seconds %.6f" % best_g)
    print("eigh_seconds %.6f" % best_e)
    print("gram_eigh_seconds %.6f" % best_t)
    print("top_eigenvalue %.17g" % w[-1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
