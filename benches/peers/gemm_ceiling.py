#!/usr/bin/env python3
"""The machine's measured GEMM ceiling with NumPy's BLAS, on all the cores BLAS uses: the best of
several N × N matrix products in f64 and in f32, as GFLOP/s (2 N³ flops per product).

It is the yardstick for the engines' throughput: railfault bench reports each engine as a
fraction of this ceiling.

Run:
    python3 benches/peers/gemm_ceiling.py [--n 2048] [--repeats 5] [--json]
"""

import argparse
import os
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import peerlib  # noqa: E402

np = peerlib.require_numpy()


def best_gflops(n, dtype, repeats):
    rng = np.random.default_rng(1)
    a = rng.standard_normal((n, n)).astype(dtype)
    b = rng.standard_normal((n, n)).astype(dtype)
    c = np.empty((n, n), dtype=dtype)
    np.matmul(a, b, out=c)  # warm-up: threads started, pages touched
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.matmul(a, b, out=c)
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best / 1e9


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=2048, help="matrix size N (default 2048)")
    ap.add_argument("--repeats", type=int, default=5, help="timed products per type")
    ap.add_argument("--json", action="store_true", help="print one JSON object line")
    args = ap.parse_args()
    if args.n < 16 or args.repeats < 1:
        peerlib.fail(f"--n {args.n} --repeats {args.repeats}: need n >= 16 and repeats >= 1")
    f64 = best_gflops(args.n, np.float64, args.repeats)
    f32 = best_gflops(args.n, np.float32, args.repeats)
    threads, blas = peerlib.blas_info()
    result = {
        "peer": "gemm",
        "gflops_f64": f64,
        "gflops_f32": f32,
        "n": args.n,
        "repeats": args.repeats,
        "numpy": np.__version__,
        "blas": blas,
        "threads": threads,
        **peerlib.machine(),
    }
    peerlib.emit(result, args.json, [
        f"GEMM ceiling ({args.n} x {args.n}, best of {args.repeats}): "
        f"f64 {f64:.1f} GFLOP/s, f32 {f32:.1f} GFLOP/s",
        f"  numpy {np.__version__}, BLAS: {blas}, {threads} threads",
    ])


if __name__ == "__main__":
    main()
