#!/usr/bin/env python3
"""NumPy peer of railfault's time-domain engine: the same exact discretisation (cubic-Hermite
input hold, shifted state) and the same analytic input, written the way a competent NumPy user
would write it.

All runs advance together: X (n × R) ← Φ X + Γ W as one matrix product per step,
[Φ Γ] @ [X; W]; the input W of all runs is built per chunk of steps with one GEMM (see
peerlib.InputSynth), the outputs Y = C̃ X + D̃ W of a chunk are one GEMM, and y² is summed per RMS
window.

Measures: wall seconds for R runs (inputs + stepping + outputs, not the loading), seconds per
run, system-steps/s (R × steps per run / seconds), and the worst relative RMS difference from
the reference mean squares that `railfault export` computed with its CPU f64 engine
(~1e-12..1e-9 expected: an independent implementation of the same method).

Run:
    railfault export --model 20 --runs 8 --out /tmp/rf-export
    python3 benches/peers/numpy_peer.py /tmp/rf-export --runs 64 [--json]
Runs beyond the exported ones repeat them (run r uses export row r mod N).
"""

import os
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import peerlib  # noqa: E402

np = peerlib.require_numpy()


def chunk_steps(n, R, budget=16 << 20):
    """Steps per chunk: 512 (long enough for efficient input and output GEMMs, measured best
    among 64..2048 here), fewer when the chunk's history ((n + 8) × T × R f64) would pass 128 MB.
    """
    return int(max(16, min(512, budget // max(1, (n + 8) * R))))


def simulate(exp, rows, T=None):
    """Mean squares (R, n_windows, p) of the runs `rows`; also the input seconds.

    z[:, t] = [x̃_t; w_t] for the samples of a chunk (n + 8 rows, R runs): a step is the one
    product z[:n, t+1] = [Φ Γ] z[:, t], and the outputs of a chunk are one GEMM [C̃ D̃] z.
    """
    n, p, R = exp.phi.shape[0], exp.c.shape[0], len(rows)
    step = np.ascontiguousarray(np.hstack([exp.phi, exp.gamma]))  # n × (n + 8)
    out = np.ascontiguousarray(np.hstack([exp.c, exp.d]))  # p × (n + 8)
    synth = peerlib.InputSynth(exp, rows)
    T = T or chunk_steps(n, R)
    z = np.zeros((n + 8, T + 1, R))
    sums = np.zeros((exp.n_windows, p, R))
    input_s = 0.0
    n0 = 0
    while n0 < exp.eval_end:
        t_len = min(T, exp.eval_end - n0)
        t0 = time.perf_counter()
        synth.chunk(n0, t_len, out=z[n:, :t_len])
        input_s += time.perf_counter() - t0
        for t in range(t_len):
            np.matmul(step, z[:, t], out=z[:n, t + 1])
        # Outputs of the samples in the evaluation windows.
        a = max(n0, exp.eval_start)
        if a < n0 + t_len:
            lo = a - n0
            y = out @ z[:, lo:t_len].reshape(n + 8, -1)  # a view: (n + 8, (t_len − lo)·R)
            y *= y
            y = y.reshape(p, t_len - lo, R)
            first = (a - exp.eval_start) // exp.window_steps
            last = (n0 + t_len - 1 - exp.eval_start) // exp.window_steps
            for win in range(first, last + 1):
                ws = exp.eval_start + win * exp.window_steps
                s, e = max(ws, a) - a, min(ws + exp.window_steps, n0 + t_len) - a
                sums[win] += y[:, s:e].sum(axis=1)
        z[:n, 0] = z[:n, t_len]
        n0 += t_len
    if not np.all(np.isfinite(sums)):
        peerlib.fail("the NumPy peer diverged (non-finite mean squares)")
    ms = (sums / exp.window_steps).transpose(2, 0, 1)
    return ms, input_s, synth.shared, T


def main():
    args, exp, rows = peerlib.export_from_args(__doc__)
    R = len(rows)
    t0 = time.perf_counter()
    ms, input_s, shared, T = simulate(exp, rows)
    seconds = time.perf_counter() - t0
    worst, by_point = peerlib.compare(exp, rows, ms)
    threads, blas = peerlib.blas_info()
    steps = exp.eval_end
    result = {
        "peer": "numpy",
        "runs": R,
        "n_steps": steps,
        "seconds": seconds,
        "seconds_per_run": seconds / R,
        "system_steps_per_s": R * steps / seconds,
        "worst_rel_rms_diff": worst,
        "rel_rms_diff_by_point": by_point,
        "input_seconds": input_s,
        "input": "shared-lines GEMM" if shared else "per-run direct",
        "chunk_steps": T,
        "model": exp.meta["model"],
        "n_states": exp.phi.shape[0],
        "numpy": np.__version__,
        "blas": blas,
        "threads": threads,
        **peerlib.machine(),
    }
    peerlib.emit(result, args.json, [
        f"numpy peer: {R} runs x {steps} steps of the {exp.meta['model']}-DOF model "
        f"({exp.phi.shape[0]} states), input: {result['input']}",
        f"  {seconds:.3f} s wall, {seconds / R:.4f} s/run, "
        f"{R * steps / seconds:.4g} system-steps/s (input synthesis {input_s:.3f} s)",
        f"  worst relative RMS difference from the reference: {worst:.3e}",
        "  by point: " + ", ".join(f"{k} {v:.2e}" for k, v in by_point.items()),
        f"  numpy {np.__version__}, BLAS: {blas}, {threads} threads",
    ])


if __name__ == "__main__":
    main()
