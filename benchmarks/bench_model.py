"""Speed of the hand model's metaball distance (report 3.2-3.3).

Times ``HandModel.distance`` and ``HandModel.distance_and_jacobian`` on the
full 26-DOF model for 1k, 10k and 40k points near the hand's surface, median
over many runs, against the plain per-point reference kernel
(``kernels.metaball``). Run with ``NUMBA_NUM_THREADS=1`` for the one-core
figure (the script sets it when it is not set); ``--parallel`` adds rows for
the multi-threaded kernel.

    python benchmarks/bench_model.py [--quick] [--runs 50] [--parallel]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

if "--parallel" not in sys.argv:
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def surface_points(model, a, n, rng):
    """Points around the ellipsoids, from inside to 1.5 half axes out (as a cloud would be)."""
    C, Ax, H = model.ellipsoids(a)
    e = rng.integers(0, len(C), n)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return C[e] + np.einsum("nij,nj->ni", Ax[e], u * H[e] * rng.uniform(0.5, 1.5, (n, 1)))


def median_ms(fn, runs):
    fn()
    ts = np.empty(runs)
    for k in range(runs):
        t0 = time.perf_counter()
        fn()
        ts[k] = time.perf_counter() - t0
    return 1e3 * float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50, help="timed runs per row (median)")
    ap.add_argument("--quick", action="store_true", help="fewer runs, no 40k row")
    ap.add_argument("--parallel", action="store_true", help="also time the threaded kernel")
    args = ap.parse_args(argv)

    import numba

    from handtrack.io.hand_file import default_hand
    from handtrack.model import kernels
    from handtrack.model.hand_model import HandModel

    runs = 20 if args.quick else max(args.runs, 1)
    sizes = (1000, 10000) if args.quick else (1000, 10000, 40000)
    model = HandModel.full(default_hand())
    m = model.arch
    rng = np.random.default_rng(0)
    a = model.zero_pose(translation=(0.0, 0.0, 400.0), rotvec=(0.3, -0.5, 0.2))
    a[6:] = 0.25 * (m.lower[6:] + m.upper[6:])

    def reference(X, jac):
        st = model.pose(a)
        return kernels.metaball(X, st.centers, st.world_to_local, m.ell_half, m.ell_links,
                                m.ell_params, st.twists, m.blend, jac, m.n_params)

    print(f"hand model metaball, full model (26 parameters, 16 ellipsoids); "
          f"os.cpu_count() = {os.cpu_count()}, numba threads = {numba.config.NUMBA_NUM_THREADS}; "
          f"median of {runs} runs, ms")
    rows = []
    for n in sizes:
        X = surface_points(model, a, n, rng)
        r_d = median_ms(lambda X=X: reference(X, False), runs)
        r_j = median_ms(lambda X=X: reference(X, True), runs)
        f_d = median_ms(lambda X=X: model.distance(X, a), runs)
        f_j = median_ms(lambda X=X: model.distance_and_jacobian(X, a), runs)
        row = [n, f_d, f_j, r_d, r_j]
        if args.parallel:
            row += [median_ms(lambda X=X: model.distance(X, a, parallel=True), runs),
                    median_ms(lambda X=X: model.distance_and_jacobian(X, a, parallel=True),
                              runs)]
        rows.append(row)
    head = f"{'points':>7} {'distance':>9} {'dist+jac':>9} {'ref dist':>9} {'ref d+j':>9}"
    if args.parallel:
        head += f" {'par dist':>9} {'par d+j':>9}"
    head += f" {'speed-up d+j':>13}"
    print(head)
    for row in rows:
        cells = "".join(f" {v:9.3f}" for v in row[1:])
        print(f"{row[0]:>7}{cells} {row[4] / row[2]:12.1f}x")


if __name__ == "__main__":
    main()
