#!/usr/bin/env python3
"""scipy.signal.lsim peer: the continuous state space ẋ = A x + B η, y = C x + D η of a
`railfault export` (a.npy, b.npy, cc.npy, dc.npy), simulated one run at a time with lsim's
default first-order hold of η sampled at dt, and reduced to RMS per window.

This is what a user would do without railfault's exact input representation. Its accuracy line
shows the first-order hold's known error: large at the axle boxes (Bw*), small at the frame
points (B*) (docs/design.md §5; the figures in docs/engines.md); it is reported, not hidden.

Measures: wall seconds for R runs (input sampling + lsim + reduction, not the loading), seconds
per run, system-steps/s, and the relative RMS differences from the export's reference.

Run:
    railfault export --model 20 --runs 2 --out /tmp/rf-export
    python3 benches/peers/scipy_lsim.py /tmp/rf-export --runs 2 [--json]
"""

import os
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import peerlib  # noqa: E402

np = peerlib.require_numpy()
scipy = peerlib.require_scipy()
from scipy import signal  # noqa: E402


def one_run(exp, row, steps):
    """Mean squares (n_windows, p) of export row `row`; also the input seconds."""
    t0 = time.perf_counter()
    synth = peerlib.InputSynth(exp, np.array([row]))
    eta = np.empty((steps, 4))
    chunk = 8192
    for n0 in range(0, steps, chunk):
        t_len = min(chunk, steps - n0)
        eta[n0 : n0 + t_len] = synth.chunk(n0, t_len)[:4, :, 0].T
    input_s = time.perf_counter() - t0
    t = exp.dt_s * np.arange(steps)
    _, y, _ = signal.lsim((exp.a, exp.b, exp.cc, exp.dc), eta, t)
    ms = np.empty((exp.n_windows, y.shape[1]))
    for w in range(exp.n_windows):
        a = exp.eval_start + w * exp.window_steps
        ms[w] = np.mean(y[a : a + exp.window_steps] ** 2, axis=0)
    return ms, input_s


def main():
    args, exp, rows = peerlib.export_from_args(__doc__)
    R = len(rows)
    steps = exp.eval_end
    t0 = time.perf_counter()
    results = [one_run(exp, r, steps) for r in rows]
    seconds = time.perf_counter() - t0
    ms = np.stack([m for m, _ in results])
    input_s = sum(s for _, s in results)
    if not np.all(np.isfinite(ms)):
        peerlib.fail("lsim diverged (non-finite mean squares)")
    worst, by_point = peerlib.compare(exp, rows, ms)
    threads, blas = peerlib.blas_info()
    frame = [p for p in exp.points if not p.startswith("Bw")]
    result = {
        "peer": "scipy_lsim",
        "runs": R,
        "n_steps": steps,
        "seconds": seconds,
        "seconds_per_run": seconds / R,
        "system_steps_per_s": R * steps / seconds,
        "worst_rel_rms_diff": worst,
        "worst_rel_rms_diff_frame": max(by_point[p] for p in frame),
        "rel_rms_diff_by_point": by_point,
        "input_seconds": input_s,
        "interp": "first-order hold (lsim default)",
        "model": exp.meta["model"],
        "n_states": exp.a.shape[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas": blas,
        "threads": threads,
        **peerlib.machine(),
    }
    peerlib.emit(result, args.json, [
        f"scipy.signal.lsim peer: {R} runs x {steps} steps of the {exp.meta['model']}-DOF model "
        f"({exp.a.shape[0]} states), first-order hold",
        f"  {seconds:.3f} s wall, {seconds / R:.4f} s/run, "
        f"{R * steps / seconds:.4g} system-steps/s (input sampling {input_s:.3f} s)",
        f"  worst relative RMS difference from the reference: {worst:.3e} "
        f"(frame points {result['worst_rel_rms_diff_frame']:.3e}; the axle boxes carry the "
        "first-order hold's error)",
        "  by point: " + ", ".join(f"{k} {v:.2e}" for k, v in by_point.items()),
        f"  scipy {scipy.__version__}, numpy {np.__version__}, BLAS: {blas}, {threads} threads",
    ])


if __name__ == "__main__":
    main()
