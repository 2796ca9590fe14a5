"""Shared helpers of the peer benchmarks: load a `railfault export`, build its track input,
compare mean squares with the reference, describe NumPy's BLAS, print results.

Not a benchmark itself; numpy_peer.py, scipy_lsim.py and gemm_ceiling.py import it. The input
follows meta.json's "input" and "ramp" entries (the same definition as railfault's
src/engine/input.rs and src/track.rs::ramp; keep them in sync).
"""

import argparse
import json
import os
import sys

EXPORT_FORMAT = "railfault-export"
EXPORT_FORMAT_VERSION = 1
MATRICES = ("phi", "gamma", "c", "d", "a", "b", "cc", "dc", "omega", "amp", "phase")


def fail(message):
    """A user error: message on stderr, exit 2 (as the railfault binary does)."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def require_numpy():
    try:
        import numpy
    except ImportError as e:
        fail(f"numpy is required ({e}); install it with `python3 -m pip install numpy`")
    return numpy


def require_scipy():
    try:
        import scipy
        import scipy.signal  # noqa: F401
    except ImportError as e:
        fail(f"scipy is required ({e}); install it with `python3 -m pip install scipy`")
    return scipy


def export_from_args(doc):
    """Parses `DIR [--runs R] [--json]` (the export peers' command line, `doc` their module
    docstring) and loads the export; returns (args, export, run indices)."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("dir", help="folder written by `railfault export`")
    ap.add_argument("--runs", type=int, default=None, help="runs R (default: all exported)")
    ap.add_argument("--json", action="store_true", help="print one JSON object line")
    args = ap.parse_args()
    exp = Export(args.dir)
    return args, exp, exp.run_indices(args.runs)


class Export:
    """The files of one export folder (see src/report/export.rs for the layout)."""

    def __init__(self, folder):
        np = require_numpy()
        meta_path = os.path.join(folder, "meta.json")
        if not os.path.isdir(folder):
            fail(f"{folder}: no such folder (make one with `railfault export --out {folder}`)")
        try:
            with open(meta_path) as f:
                meta = json.load(f)
        except (OSError, ValueError) as e:
            fail(f"{folder} is not a railfault export: cannot read meta.json ({e})")
        if meta.get("format") != EXPORT_FORMAT:
            fail(f"{folder} is not a railfault export: meta.json has no format = {EXPORT_FORMAT!r}")
        if meta.get("format_version") != EXPORT_FORMAT_VERSION:
            fail(
                f"{folder}: export format_version {meta.get('format_version')} is not "
                f"{EXPORT_FORMAT_VERSION}; re-export with this railfault"
            )
        self.meta = meta
        for name in MATRICES:
            path = os.path.join(folder, name + ".npy")
            try:
                arr = np.load(path, allow_pickle=False)
            except (OSError, ValueError) as e:
                fail(f"{folder} is not a complete railfault export: {name}.npy ({e})")
            setattr(self, name, np.ascontiguousarray(arr, dtype=np.float64))
        self.runs = int(meta["runs"])
        self.points = list(meta["points"])
        self.dt_s = float(meta["dt_s"])
        self.speed_mps = np.asarray(meta["speed_mps"], dtype=np.float64)
        self.delays_m = np.asarray(meta["delays_m"], dtype=np.float64)
        self.ramp_m = float(meta["ramp_m"])
        self.eval_start = int(meta["eval_start"])
        self.window_steps = int(meta["window_steps"])
        self.n_windows = int(meta["n_windows"])
        # The reference engine stops after the last window; so do the peers.
        self.eval_end = self.eval_start + self.n_windows * self.window_steps
        self.reference = np.asarray(meta["reference_mean_square"], dtype=np.float64)
        if self.omega.shape[0] != self.runs or self.reference.shape[0] != self.runs:
            fail(f"{folder}: meta.json says {self.runs} runs but the files disagree")

    def run_indices(self, runs):
        """Export rows used by `runs` peer runs: 0..R, cycling when R exceeds the export."""
        np = require_numpy()
        if runs is None:
            runs = self.runs
        if runs < 1:
            fail(f"--runs {runs}: need at least one run")
        return np.arange(runs) % self.runs


def ramp(x_m, ramp_m):
    """Vectorised track::ramp: (f, df/dx) of the smoothing ramp at positions x_m."""
    np = require_numpy()
    x = np.asarray(x_m, dtype=np.float64)
    if ramp_m <= 0.0:
        return (x > 0.0).astype(np.float64), np.zeros_like(x)
    s = np.clip(x / ramp_m, 0.0, 1.0)
    s2 = s * s
    f = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    df = 30.0 * s2 * (1.0 - 2.0 * s + s2) / ramp_m
    inside = (x > 0.0) & (x < ramp_m)
    f = np.where(x >= ramp_m, 1.0, np.where(inside, f, 0.0))
    df = np.where(inside, df, 0.0)
    return f, df


class InputSynth:
    """w_n = [η_1..η_4, η̇_1..η̇_4] for a chunk of steps and all runs, shape (8, T, R).

    When every run has the same lines Ω_k and speed v, the raw (unramped) η_j of run r at
    x = x_0 + v·dt·t is Re Σ_k e^{iΩ_k v dt t} · e^{iΩ_k x_0} U_rk e^{i(φ_rk − Ω_k d_j)}: a fixed
    table [cos, sin](Ω_k v dt t) (T × 2K, built once) times the chunk's coefficients (2K × 8R,
    rotated by e^{iΩ_k x_0} per chunk) gives η and dη/dx of every wheelset and run in one real
    GEMM. Otherwise (jittered lines, or different speeds) each run is evaluated directly,
    vectorised over steps and lines.
    """

    def __init__(self, exp, rows):
        np = require_numpy()
        self.np = np
        self.exp = exp
        omega = exp.omega[rows]
        amp = exp.amp[rows]
        phase = exp.phase[rows]
        speed = exp.speed_mps[rows]
        self.R = len(rows)
        self.speed = speed
        self.step_m = speed * exp.dt_s  # as src/engine/input.rs: x = (speed·dt)·n
        self.shared = bool(np.all(omega == omega[0]) and np.all(speed == speed[0]))
        d = exp.delays_m
        if self.shared:
            w = omega[0]
            q = np.empty((len(w), 8, self.R), dtype=np.complex128)
            for j in range(4):
                p_j = amp.T * np.exp(1j * (phase.T - (w * d[j])[:, None]))  # (K, R)
                q[:, j, :] = p_j
                q[:, 4 + j, :] = 1j * w[:, None] * p_j  # d/dx of e^{iΩx}
            self.omega0 = w
            self.q = q.reshape(len(w), 8 * self.R)
            self.table = None
        else:
            self.per_run = []
            for r in range(self.R):
                w = omega[r]
                q = np.empty((len(w), 8), dtype=np.complex128)
                for j in range(4):
                    p_j = amp[r] * np.exp(1j * (phase[r] - w * d[j]))
                    q[:, j] = p_j
                    q[:, 4 + j] = 1j * w * p_j
                self.per_run.append((w, np.concatenate([q.real, -q.imag])))

    def _table(self, T):
        np = self.np
        if self.table is None or self.table.shape[0] < T:
            ang = np.outer(self.step_m[0] * np.arange(T), self.omega0)
            self.table = np.hstack([np.cos(ang), np.sin(ang)])
        return self.table[:T]

    def chunk(self, n0, T, out=None):
        """w for samples n0..n0+T of every run into `out` (8, T, R; may be a strided view)."""
        np = self.np
        n = np.arange(n0, n0 + T, dtype=np.float64)
        if out is None:
            out = np.empty((8, T, self.R))
        if self.shared:
            x0 = self.step_m[0] * n0
            qr = np.exp(1j * self.omega0 * x0)[:, None] * self.q  # (K, 8R)
            coef = np.concatenate([qr.real, -qr.imag])  # Re(e q) = cos·Re q − sin·Im q
            raw = (self._table(T) @ coef).reshape(T, 8, self.R)
            self._ramp_into(raw, self.step_m[0] * n, self.speed, out)
        else:
            raw = np.empty((T, 8, self.R))
            xs = np.empty((T, self.R))
            for r, (w, coef) in enumerate(self.per_run):
                x = self.step_m[r] * n
                ang = np.outer(x, w)
                raw[:, :, r] = np.hstack([np.cos(ang), np.sin(ang)]) @ coef
                xs[:, r] = x
            self._ramp_into(raw, xs, self.speed, out)
        return out

    def _ramp_into(self, raw, x, speed, out):
        """η = f·S, η̇ = v (f'·S + f·S') with x_j = x − d_j; x is (T,) or (T, R)."""
        exp = self.exp
        xb = x[:, None] if x.ndim == 1 else x  # (T, 1) or (T, R)
        for j in range(4):
            f, df = ramp(xb - exp.delays_m[j], exp.ramp_m)
            s, ds = raw[:, j, :], raw[:, 4 + j, :]
            out[j] = f * s
            out[4 + j] = speed[None, :] * (df * s + f * ds)


def compare(exp, rows, mean_square):
    """Relative RMS differences from the reference: (worst, {point: worst}).

    mean_square has shape (R, n_windows, p); run r is compared with export row rows[r].
    """
    np = require_numpy()
    ref = exp.reference[rows]
    rel = np.abs(np.sqrt(mean_square / ref) - 1.0)
    by_point = {p: float(rel[:, :, i].max()) for i, p in enumerate(exp.points)}
    return float(rel.max()), by_point


def blas_info():
    """(threads, description) of the BLAS that NumPy uses."""
    np = require_numpy()
    try:
        from threadpoolctl import threadpool_info

        pools = [p for p in threadpool_info() if p.get("user_api") == "blas"]
        if pools:
            p = pools[0]
            return int(p["num_threads"]), f"{p.get('internal_api')} {p.get('version')}"
    except ImportError:
        pass
    try:
        import ctypes

        with open("/proc/self/maps") as f:
            libs = sorted({ln.split()[-1] for ln in f if "openblas" in ln and ".so" in ln})
        for path in libs:
            lib = ctypes.CDLL(path)
            for prefix, suffix in (("scipy_openblas", "64_"), ("scipy_openblas", ""),
                                   ("openblas", "64_"), ("openblas", "")):
                get = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
                conf = getattr(lib, f"{prefix}_get_config{suffix}", None)
                if get is not None:
                    desc = "OpenBLAS"
                    if conf is not None:
                        conf.restype = ctypes.c_char_p
                        desc = conf().decode(errors="replace").strip()
                    return int(get()), desc
    except OSError:
        pass
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        desc = f"{blas.get('name')} {blas.get('version')}"
    except Exception:  # noqa: BLE001 - the description is best effort
        desc = "unknown BLAS"
    return os.cpu_count() or 1, desc


def machine():
    """CPU count and 1-minute load average: timings on a shared machine need both."""
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    return {"cpus": os.cpu_count(), "load_avg_1min": load}


def emit(result, as_json, lines):
    """Prints the JSON line or the human lines."""
    if as_json:
        print(json.dumps(result))
    else:
        for ln in lines:
            print(ln)
