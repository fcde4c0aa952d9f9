"""Speed (and accuracy) of the one-frame fit on a synthetic tracking sequence.

A hand moving smoothly (about 2 mm, 2 degrees of global rotation and 3 degrees
of finger flexion per frame) seen by one camera at the origin looking along +z,
400 mm away: each frame's cloud is the model's visible surface (marching cubes
+ z-buffer, ``tests/fit/fit_cloud_sampler.py``) with 1 mm noise. Each frame
starts from the previous frame's result. One core (BLAS and numba single
threaded); ms per frame is the median over the frames after the first two, as
CPU time of the process's thread and as wall time (the machine is shared:
wall time is the noisier of the two).

Tables:

1. the default settings, 10 000 points, 26 DOF;
2. against ``scipy.optimize.least_squares(method='lm')`` with a
   finite-difference Jacobian on the same energy and frames;
3. ms per frame against the number of points (default E1 subset, and E1 on
   every point);
4. ms per frame against the model variant;
5. with ``--accuracy``: joint errors for the choices the defaults were made
   from (visibility, K, EDT against k-d tree), on the sequence and from far
   starts (15 mm, 15 degrees, 20 degrees on every joint).

Run: ``.venv/bin/python benchmarks/bench_fit.py [--quick] [--accuracy]``.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fit"))

from fit_cloud_sampler import far_start, sample_visible_cloud  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from handtrack.fit.frame import (  # noqa: E402
    FitSettings,
    build_objective,
    fit_frame,
    model_surface_samples,
)
from handtrack.io.hand_file import default_hand  # noqa: E402
from handtrack.model.variants import make_variant  # noqa: E402

VIEW = (0.0, 0.0, 0.0)


def sequence_poses(variant, n, step=0.1):
    """Smoothly moving full poses (26,), projected onto the variant's limits."""
    m = variant.model
    out = []
    for k in range(n):
        t = k * step
        a = m.zero_pose(translation=(-90 + 20 * np.sin(t), -10 + 10 * np.cos(t),
                                     400 + 10 * np.sin(0.5 * t)),
                        rotvec=(0.1 + 0.1 * np.sin(t), -0.2, 0.15 + 0.1 * np.cos(0.7 * t)))
        f = 0.5 + 0.4 * np.sin(t)
        a[6:] = f * np.array([0.4, 0.3, 0.5, 0.6] + [0.8, 0.0, 1.0, 0.7] * 4)
        out.append(variant.to_full(variant.project(variant.from_full(a))))
    return out


def timed(f):
    c0, w0 = time.thread_time(), time.perf_counter()
    out = f()
    return out, (time.thread_time() - c0) * 1e3, (time.perf_counter() - w0) * 1e3


def track(variant, clouds, start, settings, samples):
    """Fit every frame from the previous result; per-frame results, CPU ms, wall ms."""
    a = start
    res, cpu, wall = [], [], []
    for c in clouds:
        r, tc, tw = timed(lambda c=c, a=a: fit_frame(variant, c, a, settings,
                                                     model_samples=samples, viewpoint=VIEW))
        res.append(r)
        cpu.append(tc)
        wall.append(tw)
        a = r.params_full
    return res, np.array(cpu), np.array(wall)


def joint_err(model, a, b):
    return float(np.linalg.norm(model.joints(a) - model.joints(b), axis=1).mean())


def med(x, skip=2):
    return float(np.median(x[skip:] if len(x) > skip + 2 else x))


def line(cells, widths):
    return "  ".join(str(c).rjust(w) for c, w in zip(cells, widths, strict=True))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--accuracy", action="store_true",
                    help="also the accuracy tables behind the default settings (slow)")
    args = ap.parse_args()
    n = args.frames or (12 if args.quick else 30)
    hand = default_hand()
    v26 = make_variant("26", hand)
    m = v26.model
    poses = sequence_poses(v26, n)
    t0 = time.perf_counter()
    big = [sample_visible_cloud(m, a, n=40000, noise_mm=1.0, seed=k)
           for k, a in enumerate(poses)]
    rng = np.random.default_rng(0)
    sub = {N: [c[rng.choice(len(c), size=min(N, len(c)), replace=False)] for c in big]
           for N in (1000, 2500, 10000)}
    sub[40000] = big
    clouds = sub[10000]
    samples = model_surface_samples(m, poses[0])
    print(f"{n} frames, clouds sampled in {time.perf_counter() - t0:.1f} s; "
          f"{len(clouds[0])} points per frame (table 1), one core")
    s = FitSettings()
    print(f"defaults: {s}\n")

    # warm the numba caches
    fit_frame(v26, clouds[0], poses[0], s, model_samples=samples, viewpoint=VIEW)

    # 1. default settings
    res, cpu, wall = track(v26, clouds, poses[0], s, samples)
    errs = [joint_err(m, r.params_full, p) for r, p in zip(res, poses, strict=True)]
    print("1. default settings, 10k points, 26 DOF, E1 + E2")
    print(f"   median ms/frame: {med(cpu):.2f} CPU, {med(wall):.2f} wall "
          f"(bar <= 16 ms); max CPU {cpu[2:].max():.2f}")
    print(f"   energy evaluations/frame {np.mean([r.n_eval for r in res]):.1f}, "
          f"mean joint error {np.mean(errs):.2f} mm (max frame {np.max(errs):.2f})\n")

    # 2. against scipy's LM with a finite-difference Jacobian on the same energy
    s1 = replace(s, visibility_passes=1)  # the energy stays the one built at the start
    n_sp = min(n, 6 if args.quick else 10)
    print(f"2. ours vs scipy.optimize.least_squares(method='lm', 2-point FD Jacobian), "
          f"{n_sp} frames, same objective and start per frame")
    print(line(["frame", "ours ms", "evals", "scipy ms", "evals", "ratio", "E ours", "E scipy",
                "dE %"], [5, 8, 5, 9, 5, 7, 8, 8, 7]))
    starts = [poses[0]] + [r.params_full for r in res[:-1]]
    ratios, dEs, t_ours, t_sp = [], [], [], []
    for k in range(n_sp):
        a0, c = starts[k], clouds[k]
        r_ours, tc_o, _ = timed(lambda a0=a0, c=c: fit_frame(v26, c, a0, s1,
                                                             model_samples=samples,
                                                             viewpoint=VIEW))

        def run_scipy(a0=a0, c=c):
            obj = build_objective(m, c, a0, s1, samples, VIEW)
            out = least_squares(lambda x: obj.residuals(m, x, jacobian=False)[0], a0,
                                method="lm")
            return out

        r_sp, tc_s, _ = timed(run_scipy)
        E_sp = float(r_sp.fun @ r_sp.fun)
        dE = 100.0 * (r_ours.energy - E_sp) / E_sp
        ratios.append(tc_s / tc_o)
        dEs.append(dE)
        t_ours.append(tc_o)
        t_sp.append(tc_s)
        print(line([k, f"{tc_o:.2f}", r_ours.n_eval, f"{tc_s:.0f}", r_sp.nfev,
                    f"{tc_s / tc_o:.0f}x", f"{r_ours.energy:.4f}", f"{E_sp:.4f}", f"{dE:+.2f}"],
                   [5, 8, 5, 9, 5, 7, 8, 8, 7]))
    print(f"   median speed-up {np.median(t_sp) / np.median(t_ours):.0f}x (bar >= 100x); "
          f"energy within {max(abs(d) for d in dEs):.2f} % of scipy's (bar 1 %)")
    print("   (scipy's evals: its iterations; each also costs n_free + 1 residual calls "
          "for the FD Jacobian)\n")

    # 3. against the number of points
    print("3. ms/frame (CPU, median) against the number of cloud points, 26 DOF")
    print(line(["points", "default", "err mm", "E1 all pts", "err mm"], [7, 8, 7, 10, 7]))
    n3 = min(n, 8 if args.quick else 14)
    for N in (1000, 2500, 10000, 40000):
        row = [N]
        for st in (s, replace(s, e1_points=None)):
            rr, cc, _ = track(v26, sub[N][:n3], poses[0], st, samples)
            e = np.mean([joint_err(m, r.params_full, p) for r, p in zip(rr, poses, strict=False)])
            row += [f"{med(cc):.2f}", f"{e:.2f}"]
        print(line(row, [7, 8, 7, 10, 7]))
    print()

    # 4. against the variant
    print("4. ms/frame (CPU, median) against the variant, 10k points, default settings")
    print(line(["variant", "DOF", "ms", "evals"], [7, 4, 7, 6]))
    for name in ("6", "9", "18", "21", "26"):
        v = make_variant(name, hand, model=m if name in ("18", "21", "26") else None)
        if v.model.n_params == 26:
            start = poses[0]
        else:
            start = v.to_full(v.project(v.from_full(v.model.zero_pose(poses[0][:3],
                                                                       poses[0][3:6]))))
        smp = model_surface_samples(v.model, start)
        rr, cc, _ = track(v, clouds[:n3], start, s, smp)
        print(line([name, v.n_free, f"{med(cc):.2f}", f"{np.mean([r.n_eval for r in rr]):.1f}"],
                   [7, 4, 7, 6]))
    print()

    if args.accuracy:
        accuracy_tables(v26, poses, clouds, samples, quick=args.quick)


def accuracy_tables(v26, poses, clouds, samples, quick=False):
    """Joint errors behind the defaults: visibility, K, E2's field, robust loss."""
    m = v26.model
    flex = {
        "open": ((-90, -10, 400), (0.1, -0.2, 0.15),
                 [25, 10, 25, 25] + [25, 3, 25, 25, 25, 0, 25, 25, 25, -3, 25, 25, 25, -6, 25, 25]),
        "mixed": ((-80, 0, 420), (0.5, 0.4, 0.2),
                  [10, 30, 20, 10] + [50, 5, 60, 30, 10, 0, 20, 10, 40, -5, 70, 40, 5, -10, 10, 5]),
        "fist": ((-70, 10, 380), (-0.3, 0.2, -0.4), [40, 20, 40, 40] + [70, 0, 80, 50] * 4),
    }
    scenes = []
    rng = np.random.default_rng(7)
    n_starts = 2 if quick else 6
    for k, (t, rv, f) in enumerate(flex.values()):
        a = m.zero_pose(translation=t, rotvec=rv)
        a[6:] = np.radians(f)
        a = v26.to_full(v26.project(v26.from_full(a)))
        c = sample_visible_cloud(m, a, n=10000, noise_mm=1.0, seed=20 + k)
        scenes.append((a, c, model_surface_samples(m, a),
                       [far_start(m, a, rng) for _ in range(n_starts)]))
    base = FitSettings()
    far = dict(max_iter=60, ftol=1e-5, rigid_iter=5)
    configs = [
        ("defaults", {}),
        ("visibility none", dict(visibility="none")),
        ("visibility normal", dict(visibility="normal")),
        ("visibility occlusion, 1 pass", dict(visibility_passes=1)),
        ("e2 edt (2.5 mm voxels)", dict(e2_mode="edt")),
        ("robust (Huber 10 mm)", dict(robust=True)),
        *[(f"K = {K}", dict(K=K)) for K in (0.5, 0.6, 0.7, 0.9, 1.0)],
        ("far: no rigid first stage", dict(rigid_iter=0)),
    ]
    print("5. accuracy (mean joint error, mm): tracking = the sequence above; far = "
          f"{len(scenes)} poses x {n_starts} starts 15 mm / 15 deg / 20 deg away "
          "(max_iter 60, ftol 1e-5, rigid_iter 5)")
    print(line(["settings", "track mean", "track max", "far median", "far mean", "far ok<2mm"],
               [30, 10, 9, 10, 8, 10]))
    for label, cfg in configs:
        st = replace(base, **cfg)
        if "rigid" not in label:
            rr, _, _ = track(v26, clouds, poses[0], st, samples)
            te = [joint_err(m, r.params_full, p) for r, p in zip(rr, poses, strict=True)]
            tm, tx = f"{np.mean(te):.2f}", f"{np.max(te):.2f}"
        else:
            tm = tx = "-"
        sf = replace(st, **{**far, **{k: v for k, v in cfg.items() if k == "rigid_iter"}})
        fe = []
        for a, c, smp, starts in scenes:
            for a0 in starts:
                r = fit_frame(v26, c, a0, sf, model_samples=smp, viewpoint=VIEW)
                fe.append(joint_err(m, r.params_full, a))
        fe = np.array(fe)
        print(line([label, tm, tx, f"{np.median(fe):.2f}", f"{fe.mean():.2f}",
                    f"{(fe < 2).sum()}/{fe.size}"], [30, 10, 9, 10, 8, 10]), flush=True)


if __name__ == "__main__":
    main()
