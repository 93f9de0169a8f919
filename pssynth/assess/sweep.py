"""Parallel assessment sweeps: every scenario × design, linear and nonlinear checks.

:func:`evaluate` runs, for every scenario and every design (plus "no PSS", always):

1. the power flow of the scenario's case;
2. the linearization with the design's controllers in the PSS slots
   (:func:`pssynth.assess.designs.closed_loop_check`): least damping ratio of the
   0.05–4 Hz oscillatory modes, the inter-area mode (f, ζ), the spectral abscissa;
3. the nonlinear simulation through the scenario's disturbance;
4. the transient indices I_Pg, I_Vt, I_Efd of eq. (5.22), the first-swing peak of ΔPg of
   the observed generator (``case.study.observed_generator``) and whether it settled.

Each (scenario, design) pair is one pure task (:func:`evaluate_task`): picklable inputs
(the case, the scenario, the controllers) in, one plain record out. Failures are
records too — ``status`` is ``ok``, ``unstable`` (the linearized closed loop has an
eigenvalue with a non-negative real part; the simulation is still run and its indices
kept), ``pf-diverged``, ``no-equilibrium`` (a control limit violated at the operating
point), ``sim-failed`` or ``error`` — with the ``reason``; no scenario is dropped.

Afterwards, per scenario, IR = I_design / I_baseline (eq. 5.23) and, per design,
IN = I(scenario) / I(base point) (eq. 5.52), for each of the three indices. The base
point is :func:`pssynth.assess.scenarios.base_scenario` (the case as loaded, intact,
the standard fault); it is always evaluated (added to the scenarios if missing).

Executors: ``"processes"`` (default; :class:`concurrent.futures.ProcessPoolExecutor`
with ``workers`` processes), ``"serial"`` (in this process), any
:class:`concurrent.futures.Executor`, a ``distributed.Client`` or a Dask scheduler
address (``"tcp://host:8786"``); all submit the same :func:`evaluate_task`.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import platform
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from pssynth.assess.design import Design, _jsonable, package_versions
from pssynth.assess.indices import QUANTITIES, first_swing_peak, settled, transient_indices
from pssynth.assess.scenarios import Disturbance, Scenario, base_scenario
from pssynth.errors import CaseDataError, ConvergenceError, OptionError, PssynthError
from pssynth.powersys.case import Case
from pssynth.powersys.casefile import atomic_write_bytes_via, atomic_write_text

NO_PSS = "no PSS"
#: A run whose machines lost synchronism (see :func:`pssynth.powersys.trajectory.synchronism`).
UNSTABLE_TRANSIENT = "unstable-transient"
STATUSES = ("ok", "unstable", UNSTABLE_TRANSIENT, "pf-diverged", "no-equilibrium",
            "sim-failed", "error")
#: Statuses whose indices are valid (a simulation that ran to the end).
SIMULATED = ("ok", "unstable")
INDEX_COLUMNS = tuple(f"I_{q}" for q in QUANTITIES)
TRAJECTORY_QUANTITIES = ("Pg", "Vt", "Efd", "omega")


@dataclass(frozen=True)
class SweepSettings:
    """Numerical settings of a sweep (stored with the results).

    Parameters
    ----------
    t_end_s : float
        Simulation length (s); ``None`` in :func:`evaluate` means ``case.study.t_end_s``.
    step_s : float
        Integration step (s), fixed.
    kind : {"abs", "squared"}
        Deviation measure of the indices (5.22).
    first_swing_window_s : float
        Window after fault clearing for the first-swing peak (s).
    settle_tail_s, settle_rel : float
        ΔPg of the observed generator has settled when, over the last ``settle_tail_s``,
        it stays within ``settle_rel`` × its first-swing peak of its tail mean.
    keep_trajectories : {"base", "all", "none"}
        Which trajectories to return with the table (the base point's feed the report's
        main figures, every scenario's its per-scenario responses).
    trajectory_step_s : float or None
        Sampling step of the kept trajectories of the scenarios other than the base
        point (:func:`thin_indices`: the samples at the events and the last one kept);
        ``None`` keeps every integration step. The base point's are always kept whole.
    """

    t_end_s: float = 30.0
    step_s: float = 0.01
    kind: str = "abs"
    first_swing_window_s: float = 1.5
    settle_tail_s: float = 5.0
    settle_rel: float = 0.02
    keep_trajectories: str = "base"
    trajectory_step_s: float | None = None


def thin_indices(t: np.ndarray, step_s: float | None) -> np.ndarray:
    """Indices of the samples of a trajectory kept at a coarser step.

    The first sample at or after every multiple of ``step_s`` (from the first time),
    both samples of every repeated time (an event: the values just before and just after
    the jump) and the last sample; every index when ``step_s`` is ``None`` or not coarser
    than the samples.

    Parameters
    ----------
    t : ndarray
        Sample times (non-decreasing; a time repeats at an event).
    step_s : float or None

    Returns
    -------
    ndarray of int
        Increasing indices into ``t``.
    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    if step_s is None or n < 3:
        return np.arange(n)
    slot = np.floor((t - t[0]) / float(step_s) + 1e-9)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    keep[1:] |= slot[1:] > slot[:-1]
    ev = np.flatnonzero(np.diff(t) <= 0)
    keep[ev] = True
    keep[ev + 1] = True
    return np.flatnonzero(keep)


def _pss_map(case: Case, controllers: Mapping | None) -> dict:
    """Every in-service slot emptied, then the design's controllers put in."""
    out = {g.name: None for g in case.generators if g.in_service}
    out.update(dict(controllers or {}))
    return out


def trajectory_indices(tr, *, t0_s: float, tf_s: float | None = None, kind: str = "abs",
                       generators: Sequence[str] | None = None):
    """Indices (5.22) of a simulated trajectory, references at the first sample.

    The trajectory repeats the time of every event (the values just before and after
    the jump); the integral is taken piecewise between those repeats so that each jump
    is respected (no sample pair straddles a jump).
    """
    t = np.asarray(tr.t_s, dtype=float)
    gens = list(generators or tr.generators)
    tf = float(t[-1]) if tf_s is None else float(tf_s)
    refs = {g: {q: float(tr[f"{g}.{q}"][0]) for q in QUANTITIES} for g in gens}
    cuts = np.flatnonzero(np.diff(t) <= 0) + 1
    starts = np.concatenate(([0], cuts))
    ends = np.concatenate((cuts, [len(t)]))
    total = dict.fromkeys(QUANTITIES, 0.0)
    for a, b in zip(starts, ends):
        if b - a < 2:
            continue
        lo, hi = max(t0_s, t[a]), min(tf, t[b - 1])
        if hi <= lo:
            continue
        sig = {g: {q: np.asarray(tr[f"{g}.{q}"][a:b]) for q in QUANTITIES} for g in gens}
        ti = transient_indices(t[a:b], sig, t0_s=lo, tf_s=hi, references=refs, kind=kind)
        for q in QUANTITIES:
            total[q] += getattr(ti, q)
    return total


def evaluate_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """One scenario × design: the pure worker function of every executor.

    Parameters
    ----------
    task : mapping
        ``case`` (Case), ``scenario`` (Scenario), ``design`` (name), ``controllers``
        (mapping generator → PssController, or None for no PSS), ``settings``
        (SweepSettings), ``keep_trajectory`` (bool).

    Returns
    -------
    dict
        ``{"record": {...plain values...}, "trajectory": {column: list} or None}``.
    """
    from pssynth.assess.designs import closed_loop_check
    from pssynth.powersys import simulate, solve_power_flow

    w0, c0 = time.perf_counter(), time.process_time()
    sc: Scenario = task["scenario"]
    s: SweepSettings = task["settings"]
    base: Case = task["case"]
    rec: dict[str, Any] = {
        "scenario": sc.name, "load_share": sc.load_share, "topology": sc.topology_label,
        "disturbance": sc.disturbance.label, "is_base": sc.is_base, "design": task["design"],
        "status": "ok", "reason": "", "pf_iterations": np.nan, "slack_p_mw": np.nan,
        "min_damping": np.nan, "interarea_f_hz": np.nan, "interarea_zeta": np.nan,
        "spectral_abscissa": np.nan, **{c: np.nan for c in INDEX_COLUMNS},
        "peak_dPg": np.nan, "settled": False, "sim_steps": 0, "sim_t_end_s": np.nan}
    traj = None

    def done():
        rec["wall_s"] = time.perf_counter() - w0
        rec["cpu_s"] = time.process_time() - c0
        rec["worker_pid"] = os.getpid()
        return {"record": rec, "trajectory": traj}

    try:
        case = sc.apply(base)
    except CaseDataError as exc:
        rec.update(status="error", reason=f"scenario not applicable: {exc}")
        return done()
    pss = _pss_map(case, task.get("controllers"))
    try:
        pf = solve_power_flow(case)
    except ConvergenceError as exc:
        rec.update(status="pf-diverged", reason=f"power flow diverged: {exc}")
        return done()
    rec["pf_iterations"] = pf.iterations
    slack = case.slack_generator.name
    gi = [g.name for g in case.generators].index(slack)
    rec["slack_p_mw"] = float(pf.gen_p_mw[gi])
    try:
        chk = closed_loop_check(case, pss, pf=pf)
    except CaseDataError as exc:
        rec.update(status="no-equilibrium", reason=f"no equilibrium: {exc}")
        return done()
    except Exception as exc:  # noqa: BLE001 - recorded, never dropped
        rec.update(status="error", reason=f"linearization failed: {type(exc).__name__}: {exc}")
        return done()
    for k in ("min_damping", "interarea_f_hz", "interarea_zeta", "spectral_abscissa"):
        rec[k] = chk[k]
    if not chk["stable"]:
        rec.update(status="unstable", reason="closed loop unstable: spectral abscissa "
                   f"{chk['spectral_abscissa']:+.4g} 1/s (simulated anyway)")
    t_end = s.t_end_s
    d: Disturbance = sc.disturbance
    try:
        tr = simulate(case, pf, events=sc.events(), t_end_s=t_end, step_s=s.step_s, pss=pss)
    except ConvergenceError as exc:
        part = getattr(exc, "partial", None)
        if part is not None and len(part.t_s):
            rec["sim_t_end_s"] = float(part.t_s[-1])
        rec.update(status="sim-failed",
                   reason=_join(rec["reason"], f"simulation failed: {exc}"))
        return done()
    except CaseDataError as exc:
        rec.update(status="no-equilibrium", reason=f"no equilibrium: {exc}")
        return done()
    rec["sim_steps"] = int(tr.stats.get("steps", len(tr.t_s)))
    rec["sim_t_end_s"] = float(tr.t_s[-1])
    if task.get("keep_trajectory"):
        # kept for every run that reached its end, one that lost synchronism included
        # (its response shows how)
        t_arr = np.asarray(tr.t_s)
        ix = thin_indices(t_arr, None if sc.is_base else s.trajectory_step_s)
        traj = {"t_s": t_arr[ix].tolist()}
        for g in tr.generators:
            for q in TRAJECTORY_QUANTITIES:
                traj[f"{g}.{q}"] = np.asarray(tr[f"{g}.{q}"])[ix].tolist()
    if tr.lost_synchronism:
        # transient instability: the indices of a run whose machines slip poles measure
        # nothing; the row says when and which machine
        rec.update(status=UNSTABLE_TRANSIENT, reason=_join(
            rec["reason"], f"lost synchronism: {tr.stats['synchronism']['reason']}"))
        return done()
    obs = case.study.observed_generator or tr.generators[0]
    try:
        ind = trajectory_indices(tr, t0_s=d.t_s, kind=s.kind)
        t_arr = np.asarray(tr.t_s)
        pg = np.asarray(tr[f"{obs}.Pg"])
        # from the last sample at the clearing time on: the time repeats at the jump and
        # the first of the pair is still the faulted network
        k = max(int(np.searchsorted(t_arr, d.t_clear_s, side="right")) - 1, 0)
        peak = first_swing_peak(t_arr[k:], pg[k:], t_clear_s=d.t_clear_s,
                                window_s=s.first_swing_window_s, x_ref=float(pg[0]))
        ok = settled(t_arr, pg, tail_s=s.settle_tail_s, tol=max(s.settle_rel * peak, 1e-6))
    except PssynthError as exc:
        rec.update(status="sim-failed", reason=_join(rec["reason"],
                                                     f"trajectory not usable: {exc}"))
        return done()
    for q in QUANTITIES:
        rec[f"I_{q}"] = ind[q]
    rec["peak_dPg"] = peak
    rec["settled"] = bool(ok)
    return done()


def _join(before: str, reason: str) -> str:
    # an unstable loop whose simulation then fails keeps both reasons
    return f"{before.replace(' (simulated anyway)', '')}; {reason}" if before else reason


# ---------------------------------------------------------------------- executors

def _is_dask_client(obj) -> bool:
    return type(obj).__module__.startswith("distributed") and hasattr(obj, "submit")


def _describe_executor(executor, workers: int) -> str:
    if executor is None or executor == "processes":
        return f"processes ({workers} workers)"
    if executor == "serial":
        return "serial"
    if isinstance(executor, str):
        return f"dask scheduler {executor}"
    if _is_dask_client(executor):
        return f"dask client {getattr(executor.scheduler, 'address', '?')}"
    return type(executor).__name__


def _run(tasks: list[dict], executor, workers: int, on_result: Callable[[int, dict], None]):
    """Run every task; ``on_result(index, result)`` as each finishes."""
    if executor == "serial" or (executor in (None, "processes") and workers <= 1):
        for i, t in enumerate(tasks):
            on_result(i, evaluate_task(t))
        return
    if executor is None or executor == "processes":
        with cf.ProcessPoolExecutor(max_workers=workers) as pool:
            _drain_cf(pool, tasks, on_result)
        return
    if isinstance(executor, cf.Executor):
        _drain_cf(executor, tasks, on_result)
        return
    if isinstance(executor, str):
        Client = _dask_client_class(executor)
        with Client(executor) as client:
            _drain_dask(client, tasks, on_result)
        return
    if _is_dask_client(executor):
        _drain_dask(executor, tasks, on_result)
        return
    raise OptionError(f"executor: expected None, 'processes', 'serial', a "
                      f"concurrent.futures.Executor, a distributed.Client or a scheduler "
                      f"address, got {type(executor).__name__}", field="executor",
                      value=repr(executor))


def _dask_client_class(address: str):
    """``distributed.Client``, or a one-line error naming the ``dask`` extra."""
    try:
        from distributed import Client
    except ImportError:
        raise OptionError(f"executor {address!r}: a Dask scheduler needs the dask extra, "
                          "which is not installed; install it with: pip install "
                          "\"pssynth[dask]\", or run locally with --workers N instead of "
                          "--scheduler", field="scheduler", value=address) from None
    return Client


def _drain_cf(pool: cf.Executor, tasks, on_result):
    futs = {pool.submit(evaluate_task, t): i for i, t in enumerate(tasks)}
    for f in cf.as_completed(futs):
        on_result(futs[f], f.result())


def _drain_dask(client, tasks, on_result):
    from distributed import as_completed

    futs = [client.submit(evaluate_task, t, pure=False) for t in tasks]
    index = {f.key: i for i, f in enumerate(futs)}
    for f in as_completed(futs):
        on_result(index[f.key], f.result())


# ---------------------------------------------------------------------- results

@dataclass(frozen=True)
class SweepResult:
    """The table of a sweep, its settings, the kept trajectories, the case and designs.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per scenario × design (columns: see :func:`evaluate`).
    settings : dict
        What produced it (case, numerical settings, baseline, base point, executor,
        timings, versions, machine load).
    trajectories : pandas.DataFrame
        Long format: ``scenario``, ``design``, ``t_s`` and ``G.Pg``, ``G.Vt``, ``G.Efd``,
        ``G.omega`` per generator (by default the base point only).
    case : Case or None
    designs : tuple of Design
    """

    table: pd.DataFrame
    settings: dict
    trajectories: pd.DataFrame = field(default_factory=pd.DataFrame)
    case: Case | None = None
    designs: tuple[Design, ...] = ()

    @property
    def design_names(self) -> list[str]:
        return list(dict.fromkeys(self.table["design"]))

    def rows(self, design: str, *, topology: str | None = None,
             sweep_only: bool = True) -> pd.DataFrame:
        """Rows of one design (optionally one topology), sorted by load share."""
        t = self.table[self.table["design"] == design]
        if topology is not None:
            t = t[t["topology"] == topology]
        if sweep_only:
            t = t[~t["is_base"].astype(bool)]
        return t.sort_values("load_share")

    def trajectory(self, scenario: str, design: str) -> pd.DataFrame:
        tr = self.trajectories
        if tr.empty:
            return tr
        sel = tr[(tr["scenario"] == scenario) & (tr["design"] == design)]
        return sel.drop(columns=["scenario", "design"]).reset_index(drop=True)

    def save(self, directory: str | os.PathLike) -> Path:
        """Write ``results.csv`` (+ ``results.parquet`` with pyarrow), ``trajectories.csv``,
        ``case.toml``, ``designs/*.json``, ``settings.json`` and, last, ``manifest.json``;
        each atomically.

        The folder is claimed first (:func:`pssynth.assess.folders.claim_folder`): the
        files of an earlier run there are removed, and a non-empty folder that no
        pssynth run wrote is refused (:class:`~pssynth.assess.folders.FolderError`).
        """
        from pssynth.assess.folders import claim_folder, seal_folder

        d = claim_folder(directory, what="results")
        atomic_write_text(d / "results.csv", self.table.to_csv(index=False))
        try:
            import pyarrow  # noqa: F401

            atomic_write_bytes_via(d / "results.parquet",
                                   lambda fh: self.table.to_parquet(fh, index=False))
        except ImportError:
            pass
        if not self.trajectories.empty:
            atomic_write_text(d / "trajectories.csv",
                              self.trajectories.to_csv(index=False, float_format="%.10g"))
        if self.case is not None:
            from pssynth.powersys.casefile import save_case

            save_case(self.case, d / "case.toml")
        if self.designs:
            (d / "designs").mkdir(exist_ok=True)
            for k, des in enumerate(self.designs):
                des.save(d / "designs" / f"{k:02d}-{_slug(des.name)}.json")
        atomic_write_text(d / "settings.json",
                          json.dumps(_jsonable(self.settings), indent=2) + "\n")
        seal_folder(d, what="results")
        return d

    @classmethod
    def load(cls, directory: str | os.PathLike, *, check_manifest: bool = True
             ) -> "SweepResult":
        """Reload a saved sweep (no simulation), validating every file of the folder.

        Parameters
        ----------
        directory : path-like
            A folder written by :meth:`save`.
        check_manifest : bool
            Check the folder against its ``manifest.json`` (refuse a folder without one,
            an interrupted run's, and any file changed since or left by another run).

        Raises
        ------
        CaseDataError
            A missing, unreadable or invalid file (``settings.json``, ``results.csv`` or
            ``results.parquet``, ``trajectories.csv``, ``case.toml``, ``designs/*.json``,
            ``manifest.json``), or a file that does not match the manifest; one line
            naming the file, what was expected and what was found.
        """
        from pssynth.assess.folders import MANIFEST, check_complete, verify_folder

        d = Path(directory)
        sp = d / "settings.json"
        rerun = f"pssynth assess CASE DESIGNS -o {d}"
        if check_manifest and (d / MANIFEST).exists():
            check_complete(d, rerun=rerun)      # an interrupted run: say so first
        if not sp.exists():
            raise CaseDataError(f"{d}: not a sweep results folder (no settings.json); run "
                                "'pssynth assess ... -o DIR' first", field="results",
                                value=str(d))
        settings = _load_settings(sp)
        table = _load_table(d, settings)
        tp = d / "trajectories.csv"
        trajs = _load_trajectories(tp, table) if tp.exists() else pd.DataFrame()
        og = settings.get("observed_generator") or "G2"
        lacking = [c for c in (f"{og}.Pg", f"{og}.omega") if not trajs.empty
                   and c not in trajs.columns]
        if lacking:
            raise CaseDataError(f"{tp}: missing column(s) {lacking} of the observed "
                                f"generator {og} (settings.json); the file is from another "
                                "run or edited, rerun 'pssynth assess'",
                                field="trajectories.columns", value=lacking)
        case = None
        if (d / "case.toml").exists():
            from pssynth.powersys.casefile import load_case

            case = load_case(d / "case.toml")
        design_files = sorted((d / "designs").glob("*.json")) if (d / "designs").exists() \
            else []
        designs = tuple(Design.load(p) for p in design_files)
        if check_manifest:
            used = [p.relative_to(d).as_posix() for p in design_files]
            used += [n for n in ("settings.json", "results.csv", "results.parquet",
                                 "trajectories.csv", "case.toml") if (d / n).exists()]
            verify_folder(d, used, rerun=rerun, may_be_removed=("results.parquet",))
        return cls(table=table, settings=settings, trajectories=trajs, case=case,
                   designs=designs)


#: Keys of ``settings.json`` that the report reads, with their types.
SETTINGS_KEYS: dict[str, tuple[type, ...]] = {
    "case": (str,), "designs": (list,), "baseline": (str,), "base_point": (dict,),
    "scenarios": (list,), "n_tasks": (int,), "t_end_s": (int, float),
    "step_s": (int, float), "wall_s": (int, float), "executor": (str,)}
#: Columns of ``results.csv`` by kind (see :func:`evaluate`).
TEXT_COLUMNS = ("scenario", "topology", "disturbance", "design", "status", "reason")
BOOL_COLUMNS = ("is_base", "settled")
NUMBER_COLUMNS = ("load_share", "pf_iterations", "slack_p_mw", "min_damping",
                  "interarea_f_hz", "interarea_zeta", "spectral_abscissa", *INDEX_COLUMNS,
                  "peak_dPg", "sim_steps", "sim_t_end_s", "wall_s", "cpu_s",
                  *(f"IR_{q}" for q in QUANTITIES), *(f"IN_{q}" for q in QUANTITIES))
RESULT_COLUMNS = TEXT_COLUMNS + BOOL_COLUMNS + NUMBER_COLUMNS


def _short(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:120]


def _type_names(types: tuple[type, ...]) -> str:
    return {(str,): "text", (list,): "a list", (dict,): "an object", (int,): "an integer",
            (int, float): "a number"}.get(types, "/".join(t.__name__ for t in types))


def _load_settings(sp: Path) -> dict:
    """Read and validate ``settings.json`` of a results folder."""
    from pssynth.powersys.casefile import parse_structured, read_text_limited

    settings = parse_structured(read_text_limited(sp, "settings file"), str(sp), fmt="json",
                                what="settings file")
    if not isinstance(settings, dict):
        raise CaseDataError(f"{sp}: expected a JSON object of sweep settings, got "
                            f"{type(settings).__name__}; rerun 'pssynth assess'",
                            field="settings", value=str(sp))
    if "format" in settings and settings["format"] != "pssynth-sweep":
        raise CaseDataError(f"{sp}: format: expected 'pssynth-sweep', got "
                            f"{settings['format']!r}; is this a results folder of 'pssynth "
                            "assess'?", field="settings.format", value=settings["format"])
    for key, types in SETTINGS_KEYS.items():
        v = settings.get(key)
        if key not in settings or isinstance(v, bool) or not isinstance(v, types):
            got = "missing" if key not in settings else f"{type(v).__name__} {v!r:.40}"
            raise CaseDataError(f"{sp}: {key}: expected {_type_names(types)}, got {got}; "
                                "the folder is incomplete or edited, rerun 'pssynth assess'",
                                field=f"settings.{key}", value=v)
    bp = settings["base_point"]
    for key in ("scenario", "description"):
        if not isinstance(bp.get(key), str):
            raise CaseDataError(f"{sp}: base_point.{key}: expected text, got "
                                f"{bp.get(key)!r:.40}; rerun 'pssynth assess'",
                                field=f"settings.base_point.{key}", value=bp.get(key))
    for key in ("t_end_s", "step_s"):
        if not (np.isfinite(settings[key]) and settings[key] > 0):
            raise CaseDataError(f"{sp}: {key}: expected a positive number, got "
                                f"{settings[key]!r}", field=f"settings.{key}",
                                value=settings[key])
    for key in ("designs", "scenarios"):
        if not all(isinstance(x, str) for x in settings[key]):
            raise CaseDataError(f"{sp}: {key}: expected a list of names", field=f"settings.{key}",
                                value=None)
    og = settings.get("observed_generator")
    if og is not None and not isinstance(og, str):
        raise CaseDataError(f"{sp}: observed_generator: expected text or null, got {og!r:.40}",
                            field="settings.observed_generator", value=og)
    if "versions" in settings and not isinstance(settings["versions"], dict):
        raise CaseDataError(f"{sp}: versions: expected an object", field="settings.versions",
                            value=None)
    return settings


def _load_table(d: Path, settings: dict) -> pd.DataFrame:
    """Read ``results.parquet`` (with pyarrow) or ``results.csv`` and validate it."""
    pq, cp = d / "results.parquet", d / "results.csv"
    table = src = None
    if pq.exists():
        try:
            import pyarrow
        except ImportError:
            if not cp.exists():
                raise CaseDataError(f"{pq}: reading a parquet table needs pyarrow, which is "
                                    "not installed, and there is no results.csv; install "
                                    "it with: pip install \"pssynth[parquet]\"",
                                    field="results", value=str(pq)) from None
        else:
            src = pq
            try:
                table = pd.read_parquet(pq)
            except (OSError, ValueError, TypeError, pyarrow.ArrowException) as exc:
                # a damaged or foreign file: pyarrow's ArrowInvalid (a ValueError),
                # ArrowTypeError (a TypeError), ArrowIOError (an OSError) or another
                # ArrowException
                raise CaseDataError(f"{pq}: not a readable parquet table "
                                    f"({type(exc).__name__}: {_short(exc)}); "
                                    "delete it to use results.csv, or rerun 'pssynth assess'",
                                    field="results", value=str(pq)) from None
    if table is None:
        if not cp.exists():
            raise CaseDataError(f"{d}: no results.csv or results.parquet; rerun 'pssynth "
                                "assess ... -o DIR'", field="results", value=str(d))
        src = cp
        from pssynth.powersys.casefile import read_text_limited

        text = read_text_limited(cp, "results table", max_bytes=256 * 1024 * 1024)
        try:
            import io

            table = pd.read_csv(io.StringIO(text), keep_default_na=False,
                                na_values=["", "NaN", "nan"])
        except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
            raise CaseDataError(f"{cp}: not a readable CSV table ({_short(exc)}); rerun "
                                "'pssynth assess'", field="results", value=str(cp)) from None
        table = _fix_csv_types(table)
    _validate_table(table, src, settings)
    return table


def _validate_table(t: pd.DataFrame, src: Path, settings: dict) -> None:
    missing = [c for c in RESULT_COLUMNS if c not in t.columns]
    if missing:
        raise CaseDataError(f"{src}: missing column(s) {missing[:6]}"
                            f"{' ...' if len(missing) > 6 else ''}; expected the columns "
                            "written by 'pssynth assess' (scenario, design, status, ...); "
                            "rerun it", field="results.columns", value=missing)
    if len(t) != settings["n_tasks"]:
        raise CaseDataError(f"{src}: expected {settings['n_tasks']} rows (settings.json "
                            f"n_tasks), got {len(t)}; the table is truncated or from another "
                            "run, rerun 'pssynth assess'", field="results.rows", value=len(t))
    for c in NUMBER_COLUMNS:
        if not (pd.api.types.is_numeric_dtype(t[c]) and not pd.api.types.is_bool_dtype(t[c])):
            bad = pd.to_numeric(t[c], errors="coerce").isna() & t[c].notna()
            first = t[c][bad].iloc[0] if bad.any() else t[c].iloc[0]
            raise CaseDataError(f"{src}: column {c}: expected numbers, got {first!r:.40}; "
                                "rerun 'pssynth assess'", field=f"results.{c}", value=first)
    for c in BOOL_COLUMNS:
        if not t[c].map(lambda v: isinstance(v, (bool, np.bool_))).all():
            first = t[c][~t[c].map(lambda v: isinstance(v, (bool, np.bool_)))].iloc[0]
            raise CaseDataError(f"{src}: column {c}: expected True/False, got {first!r:.40}; "
                                "rerun 'pssynth assess'", field=f"results.{c}", value=first)
    for c in TEXT_COLUMNS:
        if c != "reason" and not t[c].map(lambda v: isinstance(v, str) and v != "").all():
            raise CaseDataError(f"{src}: column {c}: expected non-empty text in every row; "
                                "rerun 'pssynth assess'", field=f"results.{c}", value=None)
    bad = sorted(set(t["status"]) - set(STATUSES))
    if bad:
        raise CaseDataError(f"{src}: column status: expected one of {list(STATUSES)}, got "
                            f"{bad[:3]}", field="results.status", value=bad)
    if set(t["design"]) != set(settings["designs"]) or \
            set(t["scenario"]) != set(settings["scenarios"]):
        raise CaseDataError(f"{src}: the designs/scenarios of the table do not match "
                            f"settings.json ({sorted(set(t['design']))} vs "
                            f"{settings['designs']}); the folder mixes two runs, rerun "
                            "'pssynth assess' into a fresh folder", field="results.design",
                            value=None)


def _load_trajectories(tp: Path, table: pd.DataFrame) -> pd.DataFrame:
    """Read ``trajectories.csv`` and check it: numbers, and every curve complete."""
    import io

    from pssynth.powersys.casefile import read_text_limited

    text = read_text_limited(tp, "trajectory table", max_bytes=1024 * 1024 * 1024)
    if "\x00" in text:
        raise CaseDataError(f"{tp}: expected a CSV text table, got binary data; rerun "
                            "'pssynth assess'", field="trajectories", value=str(tp))
    try:
        tr = pd.read_csv(io.StringIO(text))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise CaseDataError(f"{tp}: not a readable CSV table ({_short(exc)}); rerun "
                            "'pssynth assess'", field="trajectories", value=str(tp)) from None
    missing = [c for c in ("scenario", "design", "t_s") if c not in tr.columns]
    if missing:
        raise CaseDataError(f"{tp}: missing column(s) {missing}; expected scenario, design, "
                            "t_s, G1.Pg, ...", field="trajectories.columns", value=missing)
    for c in tr.columns:
        if c in ("scenario", "design"):
            continue
        if not pd.api.types.is_numeric_dtype(tr[c]) or tr[c].isna().any():
            raise CaseDataError(f"{tp}: column {c}: expected a number in every row, got "
                                "text or an empty field; the file is damaged, rerun "
                                "'pssynth assess'", field=f"trajectories.{c}", value=None)
    ends = table.set_index(["scenario", "design"])["sim_t_end_s"]
    for (sc, des), g in tr.groupby(["scenario", "design"], sort=False):
        want = ends.get((sc, des))
        last = float(g["t_s"].iloc[-1])
        if want is None or not np.isfinite(want) or abs(last - float(want)) > 1e-6 * max(
                1.0, abs(float(want))):
            raise CaseDataError(f"{tp}: the curve of {sc} / {des} ends at t = {last:g} s, "
                                f"expected the run's end {want} s (results table); the file is "
                                "truncated or from another run, rerun 'pssynth assess'",
                                field="trajectories", value=(sc, des))
    return tr


def _fix_csv_types(t: pd.DataFrame) -> pd.DataFrame:
    for col in ("is_base", "settled"):
        if col in t and t[col].dtype == object:
            t[col] = t[col].map({"True": True, "False": False, True: True, False: False})
    for col in ("reason",):
        if col in t:
            t[col] = t[col].fillna("").astype(str)
    return t


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def _ratio(a, b):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(b > 0, a / b, np.nan)
    return r


def add_ratios(table: pd.DataFrame, baseline: str) -> pd.DataFrame:
    """Add IR_q (5.23, against ``baseline`` in the same scenario) and IN_q (5.52, against
    the same design at the base point) columns; NaN where either side has no valid
    simulation."""
    t = table.copy()
    valid = t["status"].isin(SIMULATED)
    for q in QUANTITIES:
        col = f"I_{q}"
        v = t[col].where(valid)
        b = t[t["design"] == baseline].set_index("scenario")[col].where(
            t[t["design"] == baseline].set_index("scenario")["status"].isin(SIMULATED))
        t[f"IR_{q}"] = _ratio(v, t["scenario"].map(b))
        base = t[t["is_base"].astype(bool)].set_index("design")
        bv = base[col].where(base["status"].isin(SIMULATED))
        t[f"IN_{q}"] = _ratio(v, t["design"].map(bv))
    return t


def _unique_names(designs: Sequence[Design]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for d in designs:
        n = d.name
        if n == NO_PSS:
            n = f"{n} (design)"
        if n in seen:
            seen[n] += 1
            n = f"{n}-{seen[n]}"
        else:
            seen[n] = 1
        out.append(n)
    return out


def evaluate(case: Case, designs: Sequence[Design], scenarios: Sequence[Scenario], *,
             t_end_s: float | None = None, step_s: float = 0.01, kind: str = "abs",
             baseline: str | None = None, executor=None, workers: int = 2,
             keep_trajectories: str = "base", trajectory_step_s: float | None = None,
             progress: Callable[[int, int, dict], None] | None = None) -> SweepResult:
    """Assess designs over scenarios (module notes): linear and nonlinear, in parallel.

    Parameters
    ----------
    case : Case
        The base case (the scenarios derive their cases from it).
    designs : sequence of Design
        The designs to assess; "no PSS" (every slot empty) is always added first.
    scenarios : sequence of Scenario
        E.g. :func:`pssynth.assess.scenarios.standard_sweep`; the base point is added if
        missing.
    t_end_s : float, optional
        Simulation length (s); default ``case.study.t_end_s``.
    step_s : float
        Integration step (s). Default 0.01 s: the indices agree with a 0.005 s step to
        well below 1 % on the two-area case and the sweep runs twice as fast.
    kind : {"abs", "squared"}
    baseline : str, optional
        Name of the design in the denominator of IR (5.23); default ``"nbo"`` when a
        design of that name is given, else "no PSS".
    executor : None, "processes", "serial", Executor, distributed.Client or str
        See the module notes; default local processes.
    workers : int
        Processes for the local executor.
    keep_trajectories : {"base", "all", "none"}
        Which trajectories to keep: the base point's (the report's main figures), every
        scenario's (the report's per-scenario responses too) or none.
    trajectory_step_s : float, optional
        Sampling step of the kept trajectories other than the base point's (see
        :class:`SweepSettings`); default every integration step.
    progress : callable, optional
        ``progress(done, total, record)`` after each task.

    Returns
    -------
    SweepResult
        Columns: ``scenario, load_share, topology, disturbance, is_base, design, status,
        reason, pf_iterations, slack_p_mw, min_damping, interarea_f_hz, interarea_zeta,
        spectral_abscissa, I_Pg, I_Vt, I_Efd, peak_dPg, settled, sim_steps, sim_t_end_s,
        wall_s, cpu_s, worker_pid, IR_Pg, IR_Vt, IR_Efd, IN_Pg, IN_Vt, IN_Efd``.
    """
    _check_options(kind, keep_trajectories, trajectory_step_s, executor)
    gens = [g.name for g in case.generators]
    for d in designs:
        d.check_generators(gens)
    names = _unique_names(designs)
    base, scs = _with_base_point(case, scenarios)
    settings = SweepSettings(t_end_s=float(t_end_s if t_end_s is not None
                                           else case.study.t_end_s),
                             step_s=float(step_s), kind=kind,
                             keep_trajectories=keep_trajectories,
                             trajectory_step_s=None if trajectory_step_s is None
                             else float(trajectory_step_s))
    _check_run_length(settings, scs)
    entries = [(NO_PSS, None)] + [(n, dict(d.controllers)) for n, d in zip(names, designs)]
    if baseline is None:
        baseline = "nbo" if "nbo" in names else NO_PSS
    if baseline not in [e[0] for e in entries]:
        raise OptionError(f"baseline: expected one of {[e[0] for e in entries]}, got "
                          f"{baseline!r}", field="baseline", value=baseline)
    tasks = [{"case": case, "scenario": sc, "design": n, "controllers": k,
              "settings": settings,
              "keep_trajectory": keep_trajectories == "all" or
              (keep_trajectories == "base" and sc.is_base)}
             for sc in scs for n, k in entries]
    w0 = time.perf_counter()
    load0 = os.getloadavg()
    results = _run_all(tasks, executor, workers, progress)
    wall = time.perf_counter() - w0
    table, trajectories = _frames(results, baseline)
    info = {
        "format": "pssynth-sweep", "version": 1, "case": case.name,
        "case_description": case.description, "designs": [NO_PSS] + names,
        "design_methods": {n: d.method for n, d in zip(names, designs)},
        "baseline": baseline,
        "base_point": {"scenario": base.name, "description": "the case as loaded (its own "
                       "load split), intact topology, " + base.disturbance.label},
        "scenarios": [s.name for s in scs], "n_tasks": len(tasks),
        "observed_generator": case.study.observed_generator,
        **{k: v for k, v in asdict(settings).items()},
        **_run_record(executor, workers, wall, table, load0),
    }
    return SweepResult(table=table, settings=info, trajectories=trajectories, case=case,
                       designs=tuple(designs))


def _check_options(kind: str, keep_trajectories: str, trajectory_step_s, executor) -> None:
    """Refuse a bad ``kind``, ``keep_trajectories``, ``trajectory_step_s`` or executor
    name before any work (:class:`OptionError`)."""
    if kind not in ("abs", "squared"):
        raise OptionError(f"kind: expected 'abs' or 'squared', got {kind!r}", field="kind",
                          value=kind)
    if keep_trajectories not in ("base", "all", "none"):
        raise OptionError(f"keep_trajectories: expected 'base', 'all' or 'none', got "
                          f"{keep_trajectories!r}", field="keep_trajectories",
                          value=keep_trajectories)
    if trajectory_step_s is not None and not (np.isfinite(trajectory_step_s)
                                              and trajectory_step_s > 0):
        raise OptionError(f"trajectory_step_s: expected a positive number of seconds or "
                          f"None, got {trajectory_step_s!r}", field="trajectory_step_s",
                          value=trajectory_step_s)
    if isinstance(executor, str) and executor not in ("serial", "processes"):
        _dask_client_class(executor)        # before any work: the extra is installed


def _with_base_point(case: Case, scenarios: Sequence[Scenario]):
    """(base scenario, the scenarios without repeats and with the base point first
    unless one of them is it)."""
    base = base_scenario(case, scenarios[0].disturbance if scenarios else None)
    scs = list(dict.fromkeys(scenarios))
    if not any(s.is_base and s.disturbance == base.disturbance for s in scs):
        scs = [base] + scs
    return base, scs


def _check_run_length(settings: SweepSettings, scs: Sequence[Scenario]) -> None:
    """Refuse a run length or step out of bounds, or a run that ends before a
    scenario's disturbance."""
    from pssynth.powersys.simulation import check_run_bounds

    check_run_bounds(settings.t_end_s, settings.step_s, where="evaluate")
    late = [sc for sc in scs if sc.disturbance.t_s > settings.t_end_s]
    if late:
        raise OptionError(f"evaluate: t_end_s = {settings.t_end_s:g} s ends before the "
                          f"disturbance of {late[0].name} at {late[0].disturbance.t_s:g} s; "
                          "expected a run that contains the disturbance; lengthen --t-end",
                          field="t_end_s", value=settings.t_end_s)


def _run_all(tasks: list[dict], executor, workers: int, progress) -> list[dict]:
    """Every task's result, in task order; ``progress(done, total, record)`` after each."""
    results: list[dict | None] = [None] * len(tasks)
    count = [0]

    def on_result(i: int, res: dict) -> None:
        results[i] = res
        count[0] += 1
        if progress:
            progress(count[0], len(tasks), res["record"])

    _run(tasks, executor, workers, on_result)
    return results


def _frames(results: list[dict], baseline: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(results table with IR and IN, kept trajectories) of the task results."""
    table = pd.DataFrame.from_records([r["record"] for r in results])
    # None (the case's own loads) as NaN: a float column whatever the scenarios
    table["load_share"] = table["load_share"].astype(float)
    table = add_ratios(table, baseline)
    trajs = [pd.DataFrame(r["trajectory"]).assign(scenario=r["record"]["scenario"],
                                                  design=r["record"]["design"])
             for r in results if r["trajectory"]]
    trajectories = pd.concat(trajs, ignore_index=True) if trajs else pd.DataFrame()
    if not trajectories.empty:
        cols = ["scenario", "design"] + [c for c in trajectories if c not in
                                         ("scenario", "design")]
        trajectories = trajectories[cols]
    return table, trajectories


def _run_record(executor, workers: int, wall: float, table: pd.DataFrame,
                load0) -> dict[str, Any]:
    """Where and how fast the sweep ran: the settings' executor, timing and platform
    entries."""
    return {
        "executor": _describe_executor(executor, workers), "workers": workers,
        "wall_s": wall, "cpu_s_tasks": float(table["cpu_s"].sum()),
        "load_average_start": list(load0), "load_average_end": list(os.getloadavg()),
        "cpu_count": os.cpu_count(), "platform": platform.platform(),
        "python": platform.python_version(), "versions": package_versions(),
        "status_counts": table["status"].value_counts().to_dict(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def summary_table(result: SweepResult, column: str) -> pd.DataFrame:
    """Scenarios (rows) × designs (columns) of one table column (e.g. ``min_damping``)."""
    t = result.table
    p = t.pivot(index="scenario", columns="design", values=column)
    order = list(dict.fromkeys(t["scenario"]))
    return p.loc[order, result.design_names]
