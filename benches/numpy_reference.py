#!/usr/bin/env python3
"""numpy reference of fapstream's model bench (benches/model.rs): the same data and method.

Data: 8,000 vertices x 6 people x 2 expressions x 40 frames from the same formula as the Rust
bench. Method (../shared/reference/model-method.md): uniform embedding, thin-plate GRBF with 10
centres, soft side conditions (C = pinv(G)[:, :n] @ M, G computed once for the shared angles),
geometry = mean of each person's neutral frames, uncentred SVD of the stacked coefficient
vectors per expression (via the P x P Gram matrix) and of the geometry.

Prints `checksum` (sum of |coordinates|, to check the data matches), `fit_s` and `fit_min_s`
(median and best of 7 fits), `frame_us` (one full frame from precomputed f64 coefficients) and
`feature_us` (one 70-vertex frame), one `key value` per line. With `--serve`, after the checksum
it prints `ready` and answers one timing per command line read from stdin (`fit`, `frame`,
`feature`), so a caller can interleave its own runs with numpy's and compare them under the same
machine load. With `--cold-fit`, it generates the data and prints `fit_s` of one fit in this fresh
process (first calls into numpy.linalg and OpenBLAS included, as in a one-off script).
"""

import sys
import time

import numpy as np

N, P, E, T, NC = 8000, 6, 2, 40, 10


def frames(p, e):
    i = np.arange(N, dtype=np.float64)
    x0 = 60.0 * (np.modf(i * 0.618034)[0] - 0.5)
    y0 = 80.0 * (np.modf(i * 0.414214)[0] - 0.5)
    x = x0 * (1.0 + 0.05 * p)
    y = y0 * (1.0 - 0.03 * p)
    z = 30.0 - (x * x + y * y) / 150.0 + (1.0 + 0.3 * p) * np.exp(-((x - 5.0) ** 2) / 200.0)
    out = np.empty((T, 3 * N))
    skew = 0.1 * (p - 2.5) / 2.5
    amp = (0.8 + 0.1 * p) * (1.0 + 0.5 * e)
    for t in range(T):
        w = 2 * np.pi * t / T
        a = (0.5 - 0.5 * np.cos(w + skew * np.sin(w))) ** 1.5
        noise = 0.02 * np.sin(12.9898 * i + 78.233 * t + 37.719 * p + 11.13 * e)
        dz = amp * a * 2.0 * np.sin(x0 * (0.05 + 0.02 * e))
        dy = amp * a * a * np.cos(y0 * 0.04 + p)
        out[t, 0::3] = x + noise
        out[t, 1::3] = y + dy - noise
        out[t, 2::3] = z + dz + noise
    return out


CENTRES = np.stack(
    [np.cos(2 * np.pi * np.arange(NC) / NC), np.sin(2 * np.pi * np.arange(NC) / NC)], axis=1
)


def psi(thetas):
    x = np.stack([np.cos(thetas), np.sin(thetas)], axis=1)
    r = np.linalg.norm(x[:, None, :] - CENTRES[None, :, :], axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(r > 0, r * r * np.log(r), 0.0)
    return np.hstack([phi, np.ones((len(thetas), 1)), x])


def decompose(f):
    gram = f.T @ f
    vals, vecs = np.linalg.eigh(gram)
    v = vecs[:, ::-1]
    basis = f @ v
    idx = np.argmax(np.abs(basis), axis=0)
    signs = np.sign(basis[idx, np.arange(basis.shape[1])])
    signs[signs == 0] = 1
    return basis * signs, v * signs


def fit(data):
    thetas = 2 * np.pi * np.arange(T) / T
    side = np.hstack([np.vstack([np.ones(NC), CENTRES.T]), np.zeros((3, 3))])
    g = np.vstack([psi(thetas), side])
    a = np.linalg.pinv(g)[:, :T]  # once for the shared angles
    geom = np.stack([np.mean([data[(p, e)][0] for e in range(E)], axis=0) for p in range(P)], 1)
    d_basis, s_g = decompose(geom)
    motion = []
    for e in range(E):
        f = np.empty((3 * N * (NC + 3), P))
        for p in range(P):
            c = a @ (data[(p, e)] - geom[:, p])
            f[:, p] = c.reshape(-1)
        motion.append(decompose(f))
    return d_basis, s_g, motion


class Reference:
    """The data, the fitted model and the prepared synthesis inputs, timed one call at a time."""

    def __init__(self):
        self.data = {(p, e): frames(p, e) for p in range(P) for e in range(E)}
        self.checksum = sum(float(np.sum(np.abs(v))) for v in self.data.values())
        self.time_fit()
        d_basis, s_g, motion = self.model
        e_basis, s_b = motion[0]
        self.base = d_basis @ s_g.mean(axis=0)
        # Precomputed coefficients, f64.
        self.coef = (e_basis @ s_b.mean(axis=0)).reshape(NC + 3, 3 * N)
        verts = np.arange(70) * (N // 70)
        cols = (3 * verts[:, None] + np.arange(3)[None, :]).reshape(-1)
        self.sub_c = np.ascontiguousarray(self.coef[:, cols])
        self.sub_b = self.base[cols]

    def time_fit(self):
        t0 = time.perf_counter()
        self.model = fit(self.data)
        return time.perf_counter() - t0

    def time_frame(self, reps=500):
        return time_synthesis(self.base, self.coef, reps)

    def time_feature(self, reps=5000):
        return time_synthesis(self.sub_b, self.sub_c, reps)


def time_synthesis(base, coef, reps):
    """Microseconds per frame base + psi(theta) @ coef, over `reps` frames."""
    t0 = time.perf_counter()
    for k in range(reps):
        v = base + psi(np.array([k * 0.013]))[0] @ coef
    del v
    return (time.perf_counter() - t0) / reps * 1e6


def serve(ref):
    """Answers one timing per line read: `fit` -> seconds, `frame` / `feature` -> us."""
    print("ready", flush=True)
    for line in sys.stdin:
        cmd = line.strip()
        if cmd == "fit":
            print(ref.time_fit(), flush=True)
        elif cmd == "frame":
            print(ref.time_frame(), flush=True)
        elif cmd == "feature":
            print(ref.time_feature(), flush=True)
        else:
            break


def main():
    if "--cold-fit" in sys.argv:
        # One fit in this fresh process, as a one-off training script would run it.
        data = {(p, e): frames(p, e) for p in range(P) for e in range(E)}
        time.sleep(0.2)
        t0 = time.perf_counter()
        fit(data)
        print("fit_s", time.perf_counter() - t0)
        return
    ref = Reference()
    print("checksum", ref.checksum, flush=True)
    if "--serve" in sys.argv:
        serve(ref)
        return
    times = sorted(ref.time_fit() for _ in range(7))
    print("fit_s", times[len(times) // 2])
    print("fit_min_s", times[0])
    print("frame_us", ref.time_frame(2000))
    print("feature_us", ref.time_feature(20000))


if __name__ == "__main__":
    main()
