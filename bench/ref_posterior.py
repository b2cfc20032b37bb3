#!/usr/bin/python3
"""numpy reference for bench_posterior: the same closed forms as ssm_pca.h, in numpy.

usage: ref_posterior.py posterior DIR M D NOBS REPEATS
         DIR/modes.f64 (M x D), mean.f64 (D), var.f64 (M), obs_idx.i64 (NOBS), obs.f64 (NOBS x 3,
         in the model frame), sd.f64 (NOBS). Posterior with the pose given (identity):
         P = I + Q S^-1 Q^T (Q: M x 3n, rows sqrt(lambda_i) v_i at the observed coordinates),
         c = P^-1 Q S^-1 (y - mean_obs), mean = mean + V^T (sqrt(lambda) c), then the posterior
         modes: eigh(sqrt(lambda) P^-1 sqrt(lambda)) and E^T V.
       ref_posterior.py nystrom DIR N S R REPEATS
         DIR/points.f64 (N x 3), landmarks.i64 (S), SIGMA and SCALE in DIR/kernel.txt. Nystrom of
         scale exp(-|x - y|^2 / sigma^2): eigh(K_SS), F = K_NS U_r D_r^-1/2, eigh(F^T F), the 3r x 3N modes.
Prints "name value" lines, seconds as the best of REPEATS runs (process CPU time), and the
results it checks against (written to DIR/*_ref.f64). Run it single-threaded:
OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1.
"""
import sys
import time

import numpy as np


def cpu():
    return time.process_time()


def posterior(d, m, dim, n, reps):
    V = np.fromfile(d + "/modes.f64", dtype="<f8").reshape(m, dim)
    mu = np.fromfile(d + "/mean.f64", dtype="<f8")
    lam = np.fromfile(d + "/var.f64", dtype="<f8")
    idx = np.fromfile(d + "/obs_idx.i64", dtype="<i8")
    y = np.fromfile(d + "/obs.f64", dtype="<f8").reshape(n, 3)
    sd = np.fromfile(d + "/sd.f64", dtype="<f8")
    cols = (3 * idx[:, None] + np.arange(3)[None, :]).ravel()
    w = np.repeat(1.0 / sd ** 2, 3)
    sl = np.sqrt(lam)
    best_mean, best_model = 1e300, 1e300
    for _ in range(reps):
        t0 = cpu()
        Q = V[:, cols] * sl[:, None]
        P = np.eye(m) + (Q * w[None, :]) @ Q.T
        r = y.ravel() - mu[cols]
        c = np.linalg.solve(P, Q @ (w * r))
        mean = mu + V.T @ (sl * c)
        t1 = cpu()
        Cb = sl[:, None] * np.linalg.inv(P) * sl[None, :]
        ev, E = np.linalg.eigh(Cb)
        modes = np.ascontiguousarray(E[:, ::-1].T) @ V
        t2 = cpu()
        best_mean = min(best_mean, t1 - t0)
        best_model = min(best_model, t2 - t0)
    mean.astype("<f8").tofile(d + "/post_mean_ref.f64")
    ev[::-1].astype("<f8").tofile(d + "/post_var_ref.f64")
    print("posterior_mean", best_mean)
    print("posterior_model", best_model)
    del modes


def nystrom(d, n, s, r, reps):
    x = np.fromfile(d + "/points.f64", dtype="<f8").reshape(n, 3)
    lm = np.fromfile(d + "/landmarks.i64", dtype="<i8")
    sigma, scale = [float(v) for v in open(d + "/kernel.txt").read().split()]
    best = 1e300
    for _ in range(reps):
        t0 = cpu()
        xs = x[lm]
        d2 = ((xs[:, None, :] - xs[None, :, :]) ** 2).sum(-1)
        kss = scale * np.exp(-d2 / sigma ** 2)
        ev, U = np.linalg.eigh(kss)
        ev, U = ev[::-1][:r], U[:, ::-1][:, :r]
        d2n = (x * x).sum(1)[:, None] + (xs * xs).sum(1)[None, :] - 2.0 * x @ xs.T
        kns = scale * np.exp(-np.maximum(d2n, 0.0) / sigma ** 2)
        F = kns @ (U / np.sqrt(ev)[None, :])
        om, W = np.linalg.eigh(F.T @ F)
        om, W = om[::-1], W[:, ::-1]
        phi = F @ (W / np.sqrt(om)[None, :])
        modes = np.zeros((3 * r, 3 * n))   # the model's layout, as ssm_gp_model writes it
        for a in range(3):
            modes[a::3, a::3] = phi.T
        t1 = cpu()
        best = min(best, t1 - t0)
    om.astype("<f8").tofile(d + "/nystrom_om_ref.f64")
    print("nystrom", best)
    del phi, modes


def main():
    kind, d = sys.argv[1], sys.argv[2]
    a, b, c, reps = int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6])
    print("numpy", np.__version__)
    if kind == "posterior":
        posterior(d, a, b, c, reps)
    else:
        nystrom(d, a, b, c, reps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
