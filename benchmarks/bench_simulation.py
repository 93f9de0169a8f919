"""Wall and CPU time of the 30 s fault run (bolted fault at the case's study bus and time,
cleared after the study duration) of ``two-area`` and ``kundur``: median of 5, fixed 5 ms
step and with step control; steps, Newton iterations, LU factorizations and Jacobian
evaluations; ratio to the 0.5 s aim and to a baseline commit.

The baseline is the same benchmark run on another commit's code: its ``pssynth`` is
exported with ``git archive`` into a temporary directory and this script runs there in a
subprocess (``PYTHONPATH`` pointing at it), case by case interleaved with the current
code, so that both are measured on the same machine at about the same load. CPU time (``time.process_time``) is reported beside the
wall time because the machine is shared: wall times move with the load, CPU times much
less.

The simulator's fixed-step cost is dominated by per-call overhead of small NumPy/SciPy
operations (tens of them per Newton iteration on arrays of a few hundred entries), so its
wall time moves with the machine's per-call speed more than with its FLOP rate. The
script therefore also prints a machine reference measured in the same process: the
median time of one NumPy ufunc call on a 10-element array and of one SciPy CSR
matrix–vector product (300 × 300, 2 % dense), and the cost per integration step.

Each case and mode runs on the default engine (compiled ordinary steps,
:mod:`pssynth.powersys.compiled`) and on the NumPy reference engine in the same process,
and the ratio is printed; the time of the first (1 s) run, which loads the compiled
code from numba's cache (or compiles it, 40–50 s on a 2-core machine, on a fresh install), is printed too.

Measured 2026-12-16 (2-vCPU VM, one core, the other busy; NumPy ufunc call 1.3 µs), median
of 5, compiled against NumPy engine: two-area fixed 5 ms 0.318 s / 1.495 s, kundur
0.369 s / 2.473 s; with step control 0.281 s / 0.711 s and 0.296 s / 1.119 s.

Run: ``python benchmarks/bench_simulation.py [--baseline COMMIT | --no-baseline]
[--no-numpy] [--repeat N]`` from the repository (``PYTHONPATH=.`` when the installed package points
elsewhere).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

AIM_S = 0.5
#: The commit before the simulator was reworked for speed.
BASELINE = "da41e88"
CASES = ("two-area", "kundur")
MODES = {"fixed 5 ms": {},
         "step control": dict(step_control=True, max_step_s=0.05, rtol=1e-4, atol=1e-5)}


def bench(name: str, repeat: int = 5, engine: str | None = None, **opts) -> dict:
    from pssynth import cases
    from pssynth.powersys import Fault, simulate, solve_power_flow

    c = cases.load(name)
    pf = solve_power_flow(c)
    ev = [Fault(bus=c.study.fault_bus, t_on_s=c.study.fault_t_s,
                duration_s=c.study.fault_duration_s)]
    if engine is not None:          # (a baseline commit may predate the option)
        opts = dict(opts, engine=engine)
    w0 = time.perf_counter()
    simulate(c, pf, events=ev, t_end_s=1.0, **opts)   # warm-up (imports, compiled code)
    warm = time.perf_counter() - w0
    walls, cpus = [], []
    tr = None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        tr = simulate(c, pf, events=ev, t_end_s=30.0, **opts)
        cpus.append(time.process_time() - c0)
        walls.append(time.perf_counter() - w0)
    st = tr.stats
    return dict(wall=statistics.median(walls), cpu=statistics.median(cpus),
                steps=st["steps"], rejected=st["rejected_steps"],
                newton=st["newton_iterations"], lu=st["factorizations"],
                jac=st["jacobian_evaluations"], warm=warm,
                engine=st.get("engine", "numpy"), compiled=st.get("compiled_steps", 0))


def machine_reference(repeat: int = 7) -> dict:
    """Median µs of a NumPy ufunc call on 10 entries and of a 300×300 CSR mat-vec."""
    import numpy as np
    import scipy.sparse as sp

    a = np.ones(10)
    m = sp.random(300, 300, density=0.02, format="csr", random_state=0)
    v = np.ones(300)
    out = {}
    for key, fn, k in (("ufunc_us", lambda: a + a, 20000), ("csr_matvec_us", lambda: m @ v, 5000)):
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            for _ in range(k):
                fn()
            ts.append((time.perf_counter() - t0) / k * 1e6)
        out[key] = statistics.median(ts)
    return out


def run(keys, repeat: int) -> dict:
    out = {}
    for key in keys:
        name, label, *engine = key.split("|")
        out[key] = bench(name, repeat, *engine, **MODES[label])
    return out


class Baseline:
    """Another commit's ``pssynth``, exported once, benchmarked in subprocesses."""

    def __init__(self, commit: str) -> None:
        root = Path(__file__).resolve().parents[1]
        self.tmp = tempfile.TemporaryDirectory(prefix="pssynth-baseline-")
        arch = subprocess.run(["git", "-C", str(root), "archive", commit, "pssynth"],
                              check=True, capture_output=True).stdout
        tar = Path(self.tmp.name) / "src.tar"
        tar.write_bytes(arch)
        with tarfile.open(tar) as tf:
            tf.extractall(self.tmp.name, filter="data")

    def run(self, key: str, repeat: int) -> dict:
        env = dict(os.environ, PYTHONPATH=self.tmp.name)
        out = subprocess.run([sys.executable, __file__, "--json", "--repeat", str(repeat),
                              "--only", key], env=env, check=True, capture_output=True,
                             text=True, cwd=self.tmp.name)
        return json.loads(out.stdout)[key]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline", default=BASELINE, help="commit to compare with")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--no-numpy", action="store_true",
                    help="skip the NumPy-engine reference run")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--only", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    keys = [f"{name}|{label}" for name in CASES for label in MODES]
    if args.json:          # the baseline subprocess
        print(json.dumps(run([args.only] if args.only else keys, args.repeat)))
        return
    engines = ("auto",) if args.no_numpy else ("auto", "numpy")
    base = None
    if not args.no_baseline:
        try:
            base = Baseline(args.baseline)
        except (OSError, subprocess.CalledProcessError) as exc:
            print(f"baseline {args.baseline}: cannot export ({exc}); skipped",
                  file=sys.stderr)
    load0 = os.getloadavg()[0]
    cur, old = {}, {}
    for key in keys:       # interleaved, so that all see about the same load
        if base is not None:
            old[key] = base.run(key, args.repeat)
        cur[key] = {e: run([f"{key}|{e}"], args.repeat)[f"{key}|{e}"] for e in engines}
    load1 = os.getloadavg()[0]
    ref = machine_reference()
    import pssynth

    print(f"pssynth from {Path(pssynth.__file__).parent}; {os.cpu_count()} cores, load "
          f"average {load0:.1f} → {load1:.1f}; median of {args.repeat}")
    print(f"machine reference: NumPy ufunc call (10 entries) {ref['ufunc_us']:.2f} µs, "
          f"SciPy CSR mat-vec (300×300) {ref['csr_matvec_us']:.2f} µs")
    for key, by_engine in cur.items():
        name, label = key.split("|")
        r = by_engine["auto"]
        line = (f"{name:9s} {label:13s} wall {r['wall']:6.3f} s  cpu {r['cpu']:6.3f} s  "
                f"(aim {AIM_S} s: wall ratio {r['wall'] / AIM_S:4.2f}, "
                f"{1e6 * r['cpu'] / max(r['steps'], 1):.0f} µs cpu/step)  steps {r['steps']}"
                f" (+{r['rejected']} rejected, {r['compiled']} in compiled code), Newton "
                f"{r['newton']}, LU {r['lu']}, Jacobians {r['jac']}; engine {r['engine']}, "
                f"first 1 s run {r['warm']:.2f} s")
        if "numpy" in by_engine:
            b = by_engine["numpy"]
            line += (f"\n{'':23s}NumPy engine: wall {b['wall']:6.3f} s  cpu {b['cpu']:6.3f} s"
                     f"  steps {b['steps']}, Newton {b['newton']}, LU {b['lu']}, Jacobians "
                     f"{b['jac']}  →  compiled speed-up wall {b['wall'] / r['wall']:4.1f}x, "
                     f"cpu {b['cpu'] / r['cpu']:4.1f}x")
        if key in old:
            b = old[key]
            line += (f"\n{'':23s}baseline {args.baseline}: wall {b['wall']:6.3f} s  cpu "
                     f"{b['cpu']:6.3f} s  steps {b['steps']}, Newton {b['newton']}, LU "
                     f"{b['lu']}, Jacobians {b['jac']}  →  speed-up wall "
                     f"{b['wall'] / r['wall']:4.1f}x, cpu {b['cpu'] / r['cpu']:4.1f}x")
        print(line)


if __name__ == "__main__":
    main()
