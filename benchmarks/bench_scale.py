"""The benchmark systems at scale: ``ieee39``, ``ieee68``, ``ieee145`` (issue 19).

For each case, medians of ``--repeat`` runs (default 3) in this process:

- the power flow (``solve_power_flow``);
- the linearization and all modes (``linearize`` + ``modal_analysis``, dense eig of
  the state matrix);
- the 20 s run through the case's study fault (``case.study``), fixed 5 ms step, on the
  compiled engine (ordinary steps in numba, bordered block LU of the iteration matrix
  above 150 equations: ``pssynth.powersys.compiled.lu``) and on the NumPy engine
  (SuperLU above 150 equations), with their ratio; the first (1 s) run, which loads the
  compiled code from numba's cache, is excluded and printed;
- the whole CLI call ``pssynth simulate CASE --t-end 20 --engine compiled`` in a fresh
  interpreter (imports, numba cache load, the run, the table; with
  ``--allow-loss-of-synchronism``, since the open-loop ``ieee68`` loses a machine late
  in the 20 s and the CLI would exit 1).

Then the envelope assessment of ``ieee68`` (no PSS) over its ``--scenarios sweep``
envelope (the load scalings × the intact network and the N−1 tie outages named in the
case file, each with the study fault, 20 s at the assessment's 0.01 s step) through
``pssynth.assess.sweep.evaluate``, on the local process pool and on a Dask
``LocalCluster`` of as many single-threaded worker processes (when ``distributed``
imports; ``--no-dask`` skips it).

Every figure is printed against its target of issue 19 with ``met`` / ``NOT met``, and
all of them are written to ``--json`` (default ``benchmarks/bench_scale_result.json``,
which ``docs/benchmark_speed.md`` quotes). Run pinned to one core, as the targets are
stated for one core::

    taskset -c 0 python benchmarks/bench_scale.py [--repeat 3] [--cases ieee68,...]
        [--no-assess] [--no-dask] [--workers 2] [--json PATH]

(``PYTHONPATH=.`` when the installed package points elsewhere.) The workers of the pool
and of the Dask cluster inherit the affinity: on one core they share it, so the
assessment's figure is the one-core cost of the envelope, and the two executors are
compared on equal terms.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

CASES = ("ieee39", "ieee68", "ieee145")
#: (quantity, case) -> target (s) of issue 19
TARGETS = {("sim_compiled", "ieee68"): 2.0, ("cli", "ieee68"): 5.0,
           ("sim_compiled", "ieee145"): 10.0, ("lin_modes", "ieee68"): 0.5,
           ("lin_modes", "ieee145"): 3.0}
T_END_S = 20.0


def _median_time(fn, repeat: int) -> tuple[float, float, object]:
    """Median wall and CPU time (this process) of ``repeat`` calls, and the last result."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        cpus.append(time.process_time() - c0)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), statistics.median(cpus), out


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _verdict(key: tuple[str, str], wall: float, cpu: float) -> str:
    """The target line: met / NOT met on the wall time, and on the CPU time (the wall
    time on a shared core includes the other processes' turns)."""
    target = TARGETS.get(key)
    if target is None:
        return ""
    w = "met" if wall <= target else "NOT met"
    c = "met" if cpu <= target else "NOT met"
    return f"  (target {target:g} s: wall {w}, cpu {c})"


def bench_case(name: str, repeat: int) -> dict:
    """Power flow, linearization + modes, 20 s fault run on both engines, CLI call."""
    from pssynth import cases
    from pssynth.powersys import Fault, linearize, simulate, solve_power_flow
    from pssynth.powersys.modal import modal_analysis

    c = cases.load(name)
    t_pf, _, pf = _median_time(lambda: solve_power_flow(c), repeat)

    def lin_modes():
        return modal_analysis(linearize(c, pf))

    lin_modes()
    t_lin, c_lin, modes = _median_time(lin_modes, repeat)
    st = c.study
    ev = [Fault(bus=st.fault_bus, t_on_s=st.fault_t_s, duration_s=st.fault_duration_s)]
    osc = [float(z) for z, f in zip(modes.zeta, modes.f_hz) if f > 0.05]
    out = dict(case=name, power_flow_s=t_pf, lin_modes_s=t_lin, lin_modes_cpu_s=c_lin,
               n_states=len(modes.state_names), least_damping=min(osc) if osc else None)
    for engine in ("compiled", "numpy"):
        w0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            simulate(c, pf, events=ev, t_end_s=1.0, engine=engine)
        first = time.perf_counter() - w0
        t, cpu, tr = _median_time(lambda: simulate(c, pf, events=ev, t_end_s=T_END_S,
                                                   engine=engine), repeat)
        s = tr.stats
        out[engine] = dict(wall_s=t, cpu_s=cpu, first_1s_run_s=first, steps=s["steps"],
                           compiled_steps=s.get("compiled_steps", 0),
                           newton=s["newton_iterations"], lu=s["factorizations"],
                           jacobians=s["jacobian_evaluations"],
                           limit_switches=s["limit_switches"], engine=s["engine"],
                           equations=int(tr.nx + tr.ny), status=tr.status,
                           lost_synchronism=bool(tr.lost_synchronism))
    out["ratio_numpy_over_compiled"] = out["numpy"]["wall_s"] / out["compiled"]["wall_s"]
    out["cli_s"], out["cli_cpu_s"] = _cli_time(name, repeat)
    return out


def _cli_time(name: str, repeat: int) -> tuple[float, float]:
    """Median wall time of ``pssynth simulate NAME --t-end 20 --engine compiled
    --allow-loss-of-synchronism`` in a fresh interpreter (this one's, with this checkout first on the path)."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    cmd = [sys.executable, "-c", "from pssynth.cli import app; app()", "simulate", name,
           "--t-end", f"{T_END_S:g}", "--engine", "compiled", "--allow-loss-of-synchronism"]
    times, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), _children_cpu()
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        times.append(time.perf_counter() - t0)
        cpus.append(_children_cpu() - c0)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd[3:])} exited {p.returncode}: "
                               f"{p.stderr.strip()[-400:]}")
    return statistics.median(times), statistics.median(cpus)


def _envelope(case):
    """The ``--scenarios sweep`` envelope of ``case``, each point with the study fault."""
    from pssynth.assess.scenario_sets import parse_scenarios
    from pssynth.assess.scenarios import Disturbance

    d = Disturbance.standard(case)
    return [dataclasses.replace(sc, disturbance=d) for sc in parse_scenarios("sweep", case)]


def bench_assess(repeat: int, workers: int, dask: bool) -> dict:
    """The envelope assessment of ieee68 (no PSS) on the local pool and on Dask."""
    from pssynth import cases
    from pssynth.assess.sweep import evaluate

    c = cases.load("ieee68")
    scs = _envelope(c)
    out: dict = dict(case="ieee68", scenarios=len(scs), workers=workers, t_end_s=T_END_S)

    def run(executor):
        return evaluate(c, [], scs, t_end_s=T_END_S, executor=executor, workers=workers,
                        keep_trajectories="none")

    c0 = _children_cpu()
    t, _, res = _median_time(lambda: run("processes"), repeat)
    tab = res.table
    out["pool"] = dict(wall_s=t, workers_cpu_s=(_children_cpu() - c0) / repeat, tasks=len(tab), status=tab["status"].value_counts().to_dict(),
                       task_wall_median_s=float(tab["wall_s"].median()))
    if dask:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:
            out["dask"] = dict(error=f"distributed does not import: {exc}")
            return out
        t0 = time.perf_counter()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            start = time.perf_counter() - t0
            t, _, res = _median_time(lambda: run(client), repeat)
        tab = res.table
        out["dask"] = dict(wall_s=t, cluster_start_s=start, tasks=len(tab),
                           status=tab["status"].value_counts().to_dict())
    return out


def _print_case(r: dict) -> None:
    name = r["case"]
    print(f"{name}: {r['compiled']['equations']} equations, {r['n_states']} states")
    print(f"  power flow            {r['power_flow_s']:8.3f} s")
    print(f"  linearization + modes {r['lin_modes_s']:8.3f} s (cpu {r['lin_modes_cpu_s']:.3f} s)"
          + _verdict(("lin_modes", name), r["lin_modes_s"], r["lin_modes_cpu_s"]))
    for e in ("compiled", "numpy"):
        s = r[e]
        line = (f"  20 s fault run, {e:8s} {s['wall_s']:8.3f} s (cpu {s['cpu_s']:.3f} s)  "
                f"steps {s['steps']} "
                f"({s['compiled_steps']} compiled), Newton {s['newton']}, LU {s['lu']}, "
                f"limit switches {s['limit_switches']}, first 1 s run {s['first_1s_run_s']:.2f} s")
        print(line + (_verdict(("sim_compiled", name), s["wall_s"], s["cpu_s"])
                      if e == "compiled" else ""))
    print(f"  NumPy / compiled      {r['ratio_numpy_over_compiled']:8.2f}x")
    print(f"  CLI simulate --engine compiled {r['cli_s']:8.3f} s (cpu {r['cli_cpu_s']:.3f} s)"
          + _verdict(("cli", name), r["cli_s"], r["cli_cpu_s"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--no-assess", action="store_true")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=str(Path(__file__).with_name("bench_scale_result.json")))
    a = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    import pssynth
    print(f"pssynth from {Path(pssynth.__file__).parent}; {os.cpu_count()} cores, affinity "
          f"{sorted(os.sched_getaffinity(0))}, load average {load0:.1f}; median of {a.repeat}")
    result: dict = dict(date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                        machine=platform.platform(), cpu_count=os.cpu_count(),
                        affinity=sorted(os.sched_getaffinity(0)), repeat=a.repeat,
                        cases=[], targets={f"{k[0]}:{k[1]}": v for k, v in TARGETS.items()})
    for name in [x for x in a.cases.split(",") if x.strip()]:
        r = bench_case(name.strip(), a.repeat)
        _print_case(r)
        result["cases"].append(r)
    if not a.no_assess:
        r = bench_assess(a.repeat, a.workers, not a.no_dask)
        print(f"ieee68 envelope assessment (no PSS, {r['scenarios']} scenarios, "
              f"{a.workers} workers):")
        print(f"  local process pool    {r['pool']['wall_s']:8.2f} s  {r['pool']['status']}, "
              f"{r['pool']['task_wall_median_s']:.2f} s per task (median), workers' cpu "
              f"{r['pool']['workers_cpu_s']:.1f} s")
        if "dask" in r:
            d = r["dask"]
            print("  Dask                  " + (d["error"] if "error" in d else
                  f"{d['wall_s']:8.2f} s  {d['status']} (cluster start "
                  f"{d['cluster_start_s']:.1f} s, not counted)"))
        result["assess"] = r
    result["load_average"] = [load0, os.getloadavg()[0]]
    result["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f}; peak RSS of this process "
          f"{result['max_rss_mb']:.0f} MB")
    Path(a.json).write_text(json.dumps(result, indent=1, default=str) + "\n")
    print(f"written {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
