"""The ``pssynth`` command line: a thin layer over the public API.

Exit codes: 0 success; 1 a run that failed (no convergence, infeasible design, failed
certificate); 2 bad input (usage, unreadable or invalid case file). Every failure
prints one line on stderr saying what was expected, what was found and what to try.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
from typing import Callable, Optional

import typer
import typer.core
from rich.console import Console
from rich.table import Table

from pssynth.errors import (CaseDataError, LostSynchronismError, OptionError, PssynthError,
                            PssynthWarning, SynthesisInputError)

def _usage_exceptions():
    """The usage-error classes of the click behind typer (typer >= 0.20 carries its own
    copy of click; older releases use click itself)."""
    try:
        from typer._click import exceptions as exc
    except ImportError:                 # pragma: no cover - depends on the typer release
        from click import exceptions as exc
    return exc


def _given_value(exc, args: list[str]) -> Optional[str]:
    """The text given for the option a ``BadParameter`` is about (None if not found)."""
    param = getattr(exc, "param", None)
    opts = [o for o in getattr(param, "opts", []) or [] if o.startswith("-")]
    if not opts:
        return None
    for k, a in enumerate(args):
        for o in opts:
            if a == o and k + 1 < len(args):
                return args[k + 1]
            if a.startswith(o + "="):
                return a[len(o) + 1:]
    return None


class _OneLineUsageErrors(typer.core.TyperGroup):
    """The command group whose usage errors (a flag that does not parse, a missing
    argument, an unknown option) print one ``error:`` line and exit 2, instead of click's
    usage box; an interrupt prints one line and exits 130."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        exc_mod = _usage_exceptions()
        try:
            rv = super().main(args, prog_name, complete_var, False, **extra)
        except exc_mod.NoArgsIsHelpError as exc:       # no arguments: the help, as usual
            typer.echo(exc.ctx.get_help() if exc.ctx else str(exc))
            sys.exit(exc.exit_code)
        except exc_mod.UsageError as exc:
            where = exc.ctx.command_path if exc.ctx else "pssynth"
            found = _given_value(exc, sys.argv[1:] if args is None else list(args))
            _fail_line(f"{where}: {exc.format_message().rstrip('.')}"
                       + (f", got {found!r}" if found is not None else "")
                       + f"; see '{where} --help'")
            sys.exit(2)
        except exc_mod.ClickException as exc:
            _fail_line(exc.format_message())
            sys.exit(exc.exit_code)
        except typer.Abort:
            _fail_line("interrupted")
            sys.exit(130)
        if rv == 130:                   # typer turns an interrupt into exit 130
            _fail_line("interrupted")
        sys.exit(rv if isinstance(rv, int) else 0)



def _absent_flag_is_false(option):
    """``option`` (a boolean flag) with an absent value read as ``False``, not coerced.

    Typer (0.2x) coerces every option value by a Pydantic adapter that it builds on first
    use, and an absent ``--help`` flag arrives as ``None``, so that every call imported
    Pydantic (about 0.3 s, more than the rest of ``pssynth cases``). A flag given on the
    command line is a ``bool`` already and is not coerced; this makes an absent one the
    same ``False`` its default means. With a Typer that does not coerce, a no-op.
    """
    if option is None or getattr(option, "_pssynth_absent_false", False):
        return option
    process = option.process_value

    def process_value(ctx, value):
        return process(ctx, False if value is None else value)

    option.process_value = process_value
    option._pssynth_absent_false = True
    return option


class _Group(_OneLineUsageErrors):
    """The ``pssynth`` command group: one-line usage errors (its base), and the ``--help``
    flag of the group and of every command read without Pydantic (see
    :func:`_absent_flag_is_false`)."""

    def get_help_option(self, ctx):
        return _absent_flag_is_false(super().get_help_option(ctx))

    def get_command(self, ctx, cmd_name):
        cmd = super().get_command(ctx, cmd_name)
        if cmd is not None and not getattr(cmd, "_pssynth_absent_false", False):
            get_help = cmd.get_help_option
            cmd.get_help_option = lambda ctx: _absent_flag_is_false(get_help(ctx))
            cmd._pssynth_absent_false = True
        return cmd


#: Plain (click) help: Typer's Rich formatter imports rich.markdown and markdown-it
#: (about a third of a second, as much as the rest of ``pssynth --help``) and breaks the
#: docstrings' lines where the source does instead of filling paragraphs.
app = typer.Typer(cls=_Group, add_completion=False, no_args_is_help=True,
                  rich_markup_mode=None,
                  help="Robust decentralized power system stabilizer synthesis.")
console = Console()
if not console.is_terminal:  # pipes and files: do not wrap tables at 80 columns
    console = Console(width=160)


def _fail_line(exc: BaseException) -> None:
    """Print the failure as exactly one line on stderr."""
    text = " ".join(str(exc).split())
    typer.echo(f"error: {text}", err=True)


def check_output_file(path: Optional[str], flag: str) -> None:
    """Refuse an output file path that cannot be written, before any work: its folder
    must exist and be writable, and the path must not be a folder (one line, exit 2)."""
    if path is None:
        return
    import os
    from pathlib import Path

    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    why = None
    if p.is_dir():
        why = "it is a folder; give a file name"
    elif not folder.is_dir():
        why = f"no folder {folder}; create it first or give another path"
    elif not os.access(folder, os.W_OK | os.X_OK):
        why = f"the folder {folder} is not writable; give another path"
    if why:
        raise OptionError(f"{flag} {path}: cannot write there: {why}", field=flag,
                          value=path)


def _handled(fn: Callable) -> Callable:
    """Map pssynth errors to one clear line and the documented exit code."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import warnings

        try:
            with warnings.catch_warnings():
                # numerical libraries' warnings (overflow, a singular factor) are not
                # the user's message: the result's own check or error line says it
                warnings.simplefilter("ignore", RuntimeWarning)
                warnings.filterwarnings("ignore", module=r"(scipy|numpy)(\.|$)")
                return fn(*args, **kwargs)
        except (CaseDataError, OptionError, SynthesisInputError) as exc:   # bad input
            _fail_line(exc)
            raise typer.Exit(2)
        except PssynthError as exc:
            _fail_line(exc)
            raise typer.Exit(1)
        except OSError as exc:
            _fail_line(exc)
            raise typer.Exit(2)

    return wrapper


def resolve_case_with_dyr(case: str, dyr: Optional[str] = None, *, max_lines: int = 20):
    """Resolve CASE (+ ``--dyr``); print the import's substitutions and refusals on stderr.

    Imported files (PSS/E ``.raw`` [+ ``.dyr``], PST ``.m``, ANDES ``.xlsx``) print one
    ``warning:`` line per substituted or refused record (at most ``max_lines``, then a
    count); built-in names and pssynth case files print nothing.
    """
    from pssynth import cases
    from pssynth.interop import is_importable

    if dyr is None and not is_importable(case):
        return cases.load(case)
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PssynthWarning)
        c, report = cases.load_with_report(case, dyr=dyr)
    for w in caught:
        if issubclass(w.category, PssynthWarning):
            typer.echo(f"warning: {' '.join(str(w.message).split())}", err=True)
    notes = report.by_action("substituted", "refused")
    if notes:
        typer.echo(f"warning: {report.source}: {len(report.substituted)} record(s) "
                   f"substituted, {len(report.refused)} refused", err=True)
    for e in notes[:max_lines]:
        typer.echo(f"warning: {e.where}: {e.record}: {e.action}: {e.detail}", err=True)
    if len(notes) > max_lines:
        typer.echo(f"warning: ... and {len(notes) - max_lines} more", err=True)
    return c


#: Help of ``--load-model`` (every command that reads a case).
LOAD_MODEL_HELP = ("load model of the dynamics for every load: power | current | impedance, "
                   "or the shares of constant power, current and impedance of P and Q, "
                   "e.g. 'p=0,0,1;q=0,0,1' (PSS/E CONL style). Default: as the case gives "
                   "(PSS/E raw: its own parts; built-in and ANDES cases: impedance, "
                   "ANDES's PQ default)")


def _load_model_option():
    return typer.Option(None, "--load-model", help=LOAD_MODEL_HELP)


def load_case_arg(case: str, *, load_share: Optional[float] = None,
                  outage: Optional[list[str]] = None, dyr: Optional[str] = None,
                  load_model: Optional[str] = None, with_base: bool = False):
    """Resolve a CASE argument (built-in name or file) and apply the variant options.

    With ``with_base`` return ``(case, base)``: ``base`` is the case as read (with the
    load model applied) before the operating-point variants (``--load-share``,
    ``--outage``); a design file records and is checked against that one.
    """
    from pssynth import cases

    if load_model is not None:          # a bad value fails before the case is read
        from pssynth.powersys.case import parse_load_model
        try:
            parse_load_model(load_model)
        except CaseDataError as exc:
            raise OptionError(f"--load-model: {exc}", field="load-model",
                              value=load_model) from None
    c = resolve_case_with_dyr(case, dyr)
    if load_model is not None:
        c = cases.with_load_model(c, load_model)
    base = c
    if load_share is not None:
        c = cases.with_load_share(c, load_share)
    for br in outage or []:
        if br == "tie":
            c = cases.with_tie_circuit_out(c)
        else:
            c = cases.with_branch_out(c, br)
    return (c, base) if with_base else c


@app.command("cases")
@_handled
def cases_cmd() -> None:
    """List the built-in cases."""
    from pssynth import cases

    t = Table(title="built-in cases")
    t.add_column("name")
    t.add_column("what it is")
    for name, summary in cases.describe():
        t.add_row(name, summary)
    console.print(t)


@app.command("powerflow")
@_handled
def powerflow_cmd(
    case: str = typer.Argument(..., help="built-in case name or case file path"),
    load_share: Optional[float] = typer.Option(
        None, "--load-share", help="share of the swept load at node 1, in [0, 1]"),
    outage: Optional[list[str]] = typer.Option(
        None, "--outage", help="branch name to take out ('tie' = one tie circuit); repeatable"),
    q_limits: bool = typer.Option(False, "--q-limits", help="enforce generator Q limits"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON object"),
    dyr: Optional[str] = typer.Option(
        None, "--dyr", help="PSS/E dynamic data file for a .raw CASE"),
    load_model: Optional[str] = _load_model_option(),
) -> None:
    """Solve the power flow of CASE and print the bus table (the load model only checked:
    loads are constant power in the power flow)."""
    from pssynth.powersys.powerflow import solve_power_flow

    c = load_case_arg(case, load_share=load_share, outage=outage, dyr=dyr,
                      load_model=load_model)
    pf = solve_power_flow(c, enforce_q_limits=q_limits)
    if as_json:
        sys.stdout.write(json.dumps(pf.to_dict(), indent=2) + "\n")
        return
    t = Table(title=f"{c.name}: converged in {pf.iterations} iterations, "
              f"losses {pf.losses_mw:.2f} MW")
    for col in ("bus", "name", "V (pu)", "angle (deg)", "P inj (MW)", "Q inj (Mvar)"):
        t.add_column(col, justify="right")
    for r in pf.bus_table():
        t.add_row(str(r["bus"]), r["name"], f"{r['v_pu']:.5f}", f"{r['va_deg']:.3f}",
                  f"{r['p_mw']:.2f}", f"{r['q_mvar']:.2f}")
    console.print(t)
    g = Table(title="generators")
    for col in ("name", "bus", "P (MW)", "Q (Mvar)"):
        g.add_column(col, justify="right")
    for r in pf.generator_table():
        g.add_row(r["name"], str(r["bus"]), f"{r['p_mw']:.2f}", f"{r['q_mvar']:.2f}")
    console.print(g)
    b = Table(title="branches")
    for col in ("name", "from", "to", "P from (MW)", "Q from (Mvar)", "loss (MW)"):
        b.add_column(col, justify="right")
    for r in pf.branch_flows:
        b.add_row(r["name"], str(r["from"]), str(r["to"]), f"{r['p_from_mw']:.2f}",
                  f"{r['q_from_mvar']:.2f}", f"{r['loss_mw']:.3f}")
    console.print(b)


def _parse_fault(spec: str):
    from pssynth.powersys import Fault

    parts = spec.split(":")
    try:
        if len(parts) not in (3, 4):
            raise ValueError
        bus, t_on, dur = int(parts[0]), float(parts[1]), float(parts[2])
        z = complex(parts[3].replace(" ", "")) if len(parts) == 4 else 0.0
    except ValueError:
        raise OptionError(f"--fault: expected BUS:T_ON:DURATION[:Z_PU] (e.g. 6:1.0:0.15), "
                          f"got {spec!r}", field="fault", value=spec) from None
    try:
        return Fault(bus=bus, t_on_s=t_on, duration_s=dur, z_pu=z)
    except CaseDataError as exc:
        raise OptionError(f"--fault {spec}: {exc}", field="fault", value=spec) from None


def _parse_outage_at(spec: str):
    from pssynth.powersys import BranchTrip

    name, sep, t = spec.rpartition(":")
    try:
        if not sep or not name:
            raise ValueError
        return BranchTrip(name=name, t_s=float(t))
    except ValueError:
        raise OptionError(f"--outage-at: expected BRANCH:T (e.g. L7-8b:1.0), got {spec!r}",
                          field="outage-at", value=spec) from None


#: Help of ``--force-design`` (every command that reads a design file with a case).
FORCE_DESIGN_HELP = ("use the design file even if it was made on another case or on "
                     "other data of this case (default: refused, exit 2)")


def _force_design_option():
    return typer.Option(False, "--force-design", help=FORCE_DESIGN_HELP)


def check_design_case(d, path: str, base, force: bool) -> None:
    """Refuse a design made on another case (one ``error:`` line, exit 2) unless forced;
    print the warning of an unchecked or forced design."""
    note = d.check_case(base, force=force, source=path,
                        hint="pass --force-design to use it anyway")
    if note:
        typer.echo(f"warning: {note}", err=True)


def load_design_arg(path: Optional[str], case, *, base=None, force: bool = False):
    """Read a design file and check it fits the case; ``None`` passes through.

    The design's generators must be the case's; its case identity must be ``base``'s
    (the case as read, default ``case``) unless ``force``.
    """
    if path is None:
        return None
    from pssynth.assess.design import Design

    d = Design.load(path)
    d.check_generators([g.name for g in case.generators])
    check_design_case(d, path, case if base is None else base, force)
    return d


def _progress_simulation(t_end: float):
    """A rich progress bar driven by the simulator's time callback."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    err = Console(stderr=True)
    prog = Progress(TextColumn("simulating"), BarColumn(), TextColumn("t = {task.fields[t]:.2f} s"),
                    TimeElapsedColumn(), console=err, transient=True,
                    disable=not err.is_terminal)   # a pipe gets the result lines only
    task = prog.add_task("sim", total=t_end, t=0.0)

    def cb(t: float) -> None:
        prog.update(task, completed=min(t, t_end), t=t)

    return prog, cb


@app.command("simulate")
@_handled
def simulate_cmd(
    case: str = typer.Argument(..., help="built-in case name or case file path"),
    dyr: Optional[str] = typer.Option(None, "--dyr", help="PSS/E dynamic data for a .raw CASE"),
    fault: Optional[list[str]] = typer.Option(
        None, "--fault", help="BUS:T_ON:DURATION[:Z_PU] three-phase fault; repeatable. "
        "Default: the case's standard fault"),
    outage_at: Optional[list[str]] = typer.Option(
        None, "--outage-at", help="BRANCH:T trip a branch at time T; repeatable"),
    no_fault: bool = typer.Option(False, "--no-fault", help="no disturbance (a flat run)"),
    t_end: Optional[float] = typer.Option(None, "--t-end", help="end time (s); default the "
                                          "case's study length"),
    step: float = typer.Option(0.005, "--step", help="integration step (s)"),
    design: Optional[str] = typer.Option(None, "--design", help="design JSON file"),
    load_share: Optional[float] = typer.Option(None, "--load-share"),
    outage: Optional[list[str]] = typer.Option(None, "--outage",
                                               help="branch out before the run ('tie')"),
    csv: Optional[str] = typer.Option(None, "--csv", help="write t, G1.Pg, G1.omega, ... here"),
    plot: Optional[str] = typer.Option(None, "--plot", help="write a PNG of ΔPg here"),
    base: str = typer.Option("system", "--base",
                             help="per-unit base of Pg, Qg in the CSV, plot and table: "
                             "'system' (the case's MVA base) or 'machine' (each "
                             "generator's own, as the dissertation's figures)"),
    engine: str = typer.Option("auto", "--engine",
                               help="'auto' (compiled ordinary steps where possible), "
                               "'compiled' (required) or 'numpy' (the pure NumPy reference)"),
    sync_limit: float = typer.Option(180.0, "--sync-limit",
                                     help="loss of synchronism: a rotor angle more than this "
                                     "(degrees) from the centre of inertia, or a pole slip"),
    allow_loss: bool = typer.Option(False, "--allow-loss-of-synchronism",
                                    help="exit 0 even if the machines lose synchronism "
                                    "(default: exit 1)"),
    force_design: bool = _force_design_option(),
    load_model: Optional[str] = _load_model_option(),
) -> None:
    """Simulate CASE through a fault (nonlinear DAE, trapezoidal rule).

    Exit 1 if the machines lose synchronism (a rotor angle more than --sync-limit degrees
    from the centre of inertia, or a pole slip), after the CSV and plot are written;
    --allow-loss-of-synchronism makes that exit 0 (the table still says it).
    """
    from pssynth.powersys.compiled import ENGINES
    from pssynth.powersys.simulation import check_run_bounds
    from pssynth.powersys.trajectory import BASES

    if base not in BASES:
        raise OptionError(f"--base: expected one of {', '.join(BASES)}, got {base!r}",
                          field="base", value=base)
    if engine not in ENGINES:
        raise OptionError(f"--engine: expected one of {', '.join(ENGINES)}, got "
                          f"{engine!r}", field="engine", value=engine)
    if t_end is not None:
        check_run_bounds(t_end, step, names=("--t-end", "--step"), where="simulate")
    check_output_file(csv, "--csv")
    check_output_file(plot, "--plot")
    c, c_read = load_case_arg(case, load_share=load_share, outage=outage, dyr=dyr,
                              load_model=load_model, with_base=True)
    d = load_design_arg(design, c, base=c_read, force=force_design)
    events = _simulation_events(c, fault, outage_at, no_fault)
    t_end_s = t_end if t_end is not None else c.study.t_end_s
    check_run_bounds(t_end_s, step, names=("--t-end", "--step"), where="simulate")
    tr = _run_simulation(c, d, events, t_end_s, step, engine, sync_limit)
    _write_simulation(tr, c, d, csv, plot, base)
    console.print(_simulation_table(tr, c.name, base))
    if tr.lost_synchronism and not allow_loss:
        raise LostSynchronismError(
            f"simulate: {c.name} lost synchronism: "
            f"{tr.stats['synchronism']['reason']}; the disturbance is beyond what the "
            "system withstands (see 'pssynth cct CASE --bus N'); pass "
            "--allow-loss-of-synchronism to exit 0")


def _simulation_events(c, fault, outage_at, no_fault: bool) -> list:
    """The events of ``--fault`` and ``--outage-at``, else the case's standard fault
    (none with ``--no-fault``)."""
    events = [_parse_fault(f) for f in fault or []]
    events += [_parse_outage_at(o) for o in outage_at or []]
    if not events and not no_fault:
        st = c.study
        if st.fault_bus is None:
            raise CaseDataError(f"case {c.name!r} has no standard fault (study.fault_bus); "
                                "give --fault BUS:T_ON:DURATION or --no-fault", field="fault",
                                value=None)
        events = [_parse_fault(f"{st.fault_bus}:{st.fault_t_s}:{st.fault_duration_s}")]
    return events


def _run_simulation(c, d, events, t_end_s: float, step: float, engine: str,
                    sync_limit: float):
    """Simulate with a progress bar; every :class:`PssynthWarning` one line on stderr."""
    import warnings

    from pssynth.powersys import simulate, solve_power_flow

    pf = solve_power_flow(c)
    prog, cb = _progress_simulation(t_end_s)
    with prog, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PssynthWarning)
        tr = simulate(c, pf, events=events, t_end_s=t_end_s, step_s=step,
                      pss=dict(d.controllers) if d else None, progress=cb, engine=engine,
                      sync_limit_deg=sync_limit)
    for w in caught:
        if issubclass(w.category, PssynthWarning):
            typer.echo(f"warning: {' '.join(str(w.message).split())}", err=True)
    return tr


def _write_simulation(tr, c, d, csv: Optional[str], plot: Optional[str], base: str) -> None:
    """The ``--csv`` table and the ``--plot`` figure of a trajectory."""
    if csv:
        tr.to_csv(csv, base=base)
    if plot:
        label = f" with {d.name} PSS" if d else " (case PSS settings)"
        fig = tr.plot("Pg", title=f"{c.name}: ΔPg after {', '.join(tr.events) or 'no event'}"
                      f"{label}", base=base)
        from pssynth.powersys.casefile import atomic_write_bytes_via
        atomic_write_bytes_via(plot, lambda fh: fig.savefig(fh, format="png", dpi=150))


def _simulation_table(tr, case_name: str, base: str) -> Table:
    """Per generator the largest and final ΔPg and the largest Δω, with the verdict."""
    sync = tr.stats.get("synchronism", {})
    verdict = (f"LOST SYNCHRONISM: {sync['reason']}" if tr.lost_synchronism else
               f"in synchronism, largest angle from the centre of inertia "
               f"{sync.get('max_coi_deviation_deg', float('nan')):.1f}°")
    t = Table(title=f"{case_name}: simulated {tr.t_s[-1]:.2f} s in "
              f"{tr.stats.get('wall_time_s', float('nan')):.2f} s"
              f" ({tr.status}, {tr.stats.get('engine', 'numpy')} engine; {verdict})")
    for col in ("generator", f"max |ΔPg| (pu, {base} base)", "max |Δω| (pu)",
                f"final ΔPg (pu, {base} base)"):
        t.add_column(col, justify="right")
    for g in list(tr.generators):
        dp = tr.delta_of(f"{g}.Pg", base=base)
        dw = tr.delta_of(f"{g}.omega")
        t.add_row(g, f"{abs(dp).max():.4f}", f"{abs(dw).max():.2e}", f"{dp[-1]:.2e}")
    return t


@app.command("cct")
@_handled
def cct_cmd(
    case: str = typer.Argument(..., help="built-in case name or case file path"),
    bus: int = typer.Option(..., "--bus", help="faulted bus number"),
    dyr: Optional[str] = typer.Option(None, "--dyr", help="PSS/E dynamic data for a .raw CASE"),
    design: Optional[str] = typer.Option(None, "--design", help="design JSON file"),
    t_on: float = typer.Option(1.0, "--t-on", help="fault time (s)"),
    post: float = typer.Option(4.0, "--post", help="simulated time after the clearing (s)"),
    step: float = typer.Option(0.005, "--step", help="integration step (s)"),
    tol: float = typer.Option(0.005, "--tol", help="width of the final bracket (s)"),
    max_s: float = typer.Option(2.0, "--max", help="longest fault duration tried (s)"),
    sync_limit: float = typer.Option(180.0, "--sync-limit",
                                     help="loss of synchronism: a rotor angle more than this "
                                     "(degrees) from the centre of inertia, or a pole slip"),
    load_share: Optional[float] = typer.Option(None, "--load-share"),
    outage: Optional[list[str]] = typer.Option(None, "--outage",
                                               help="branch out before the run ('tie')"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON object"),
    force_design: bool = _force_design_option(),
    load_model: Optional[str] = _load_model_option(),
) -> None:
    """Critical clearing time of a three-phase fault at --bus, by bisection on simulations.

    A duration is withstood when the machines stay in synchronism (--sync-limit) up to
    --post seconds after the clearing; a failed simulation counts as not withstood.
    """
    from pssynth.powersys.simulation import check_run_bounds
    from pssynth.powersys.stability import CctOptions, critical_clearing_time

    check_run_bounds(t_on + max_s + post, step, names=("--t-on + --max + --post", "--step"),
                     where="cct")
    opts = CctOptions(t_on_s=t_on, post_clear_s=post, step_s=step, tol_s=tol, max_s=max_s,
                      sync_limit_deg=sync_limit)
    c, c_read = load_case_arg(case, load_share=load_share, outage=outage, dyr=dyr,
                              load_model=load_model, with_base=True)
    d = load_design_arg(design, c, base=c_read, force=force_design)
    err = Console(stderr=True)
    with err.status(f"bisecting the clearing time of a fault at bus {bus} ...") as st:
        r = critical_clearing_time(
            c, bus, opts, pss=dict(d.controllers) if d else None,
            progress=lambda run: st.update(
                f"{run['duration_s']:.4f} s: {'withstood' if run['stable'] else 'lost'}"))
    if as_json:
        sys.stdout.write(json.dumps(r.to_dict(), indent=2) + "\n")
        return
    if r.unstable_s is None:
        console.print(f"{c.name}: a fault at bus {bus} is withstood up to the longest "
                      f"duration tried, {r.stable_s:g} s ({len(r.runs)} simulations); "
                      "raise --max", highlight=False)
        return
    console.print(f"{c.name}: critical clearing time of a fault at bus {bus}: "
                  f"{r.stable_s:.4f} s <= CCT < {r.unstable_s:.4f} s ({len(r.runs)} "
                  f"simulations of {post:g} s after the clearing; lost = more than "
                  f"{sync_limit:g}° from the centre of inertia or a pole slip)",
                  highlight=False)


@app.command("modes")
@_handled
def modes_cmd(
    case: str = typer.Argument(..., help="built-in case name or case file path"),
    dyr: Optional[str] = typer.Option(None, "--dyr", help="PSS/E dynamic data for a .raw CASE"),
    design: Optional[str] = typer.Option(None, "--design", help="design JSON file (closed loop)"),
    load_share: Optional[float] = typer.Option(None, "--load-share"),
    outage: Optional[list[str]] = typer.Option(None, "--outage", help="branch out ('tie')"),
    all_modes: bool = typer.Option(False, "--all", help="list every mode, not only the "
                                   "oscillatory ones below 4 Hz"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON list of modes"),
    plot: Optional[str] = typer.Option(None, "--plot", help="write an s-plane PNG here"),
    force_design: bool = _force_design_option(),
    load_model: Optional[str] = _load_model_option(),
) -> None:
    """Small-signal modes of CASE: frequency, damping, kind and participation."""
    from pssynth.powersys import linearize, solve_power_flow
    from pssynth.powersys.modal import modal_analysis, plot_s_plane

    check_output_file(plot, "--plot")

    c, c_read = load_case_arg(case, load_share=load_share, outage=outage, dyr=dyr,
                              load_model=load_model, with_base=True)
    d = load_design_arg(design, c, base=c_read, force=force_design)
    pf = solve_power_flow(c)
    areas = {g.name: c.bus(g.bus).area for g in c.generators}
    if len(set(areas.values())) < 2:      # one area (e.g. an imported file without areas):
        areas = None                      # classify by the coherent groups alone
    lin = linearize(c, pf, pss=dict(d.controllers) if d else None)
    m = modal_analysis(lin, areas=areas)
    recs = m.to_records(oscillatory_only=not all_modes)
    if not all_modes:
        recs = [r for r in recs if r["f_hz"] <= 4.0]
    if plot:
        from pssynth.powersys.casefile import atomic_write_bytes_via

        fig = plot_s_plane({d.name if d else "open loop": m},
                           title=f"{c.name}: eigenvalues" + (f" with {d.name}" if d else ""))
        atomic_write_bytes_via(plot, lambda fh: fig.savefig(fh, format="png", dpi=150))
    if as_json:
        sys.stdout.write(json.dumps(recs, indent=2) + "\n")
        return
    t = Table(title=f"{c.name}: {len(m)} states" + (f", with {d.name}" if d else ""))
    for col in ("#", "real (1/s)", "imag (rad/s)", "f (Hz)", "zeta", "kind", "top states"):
        t.add_column(col, justify="right" if col not in ("kind", "top states") else "left")
    for r in recs:
        t.add_row(str(r["index"]), f"{r['real']:.4f}", f"{r['imag']:.4f}", f"{r['f_hz']:.3f}",
                  f"{r['zeta']:.4f}", r["kind"],
                  ", ".join(f"{p['state']} {p['factor']:.2f}" for p in r["participation"][:3]))
    console.print(t)


def _parse_pair(text: Optional[str], what: str):
    if text is None:
        return None
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise OptionError(f"{what}: expected two numbers A,B (e.g. 4,5), got {text!r}",
                          field=what, value=text) from None
    return (a, b)


def design_summary_line(cert: dict) -> str:
    """One line of a design certificate: certified, xi_i (where the method has them), the
    norms, and the independent full-model check."""
    chk = cert.get("full_model_check") or {}
    line = f"certified: {cert.get('certified')}"
    if cert.get("xi") is not None:
        # 3 significant digits: xi near 1e-6 (a bound that does not cover the network)
        # must not print as 0.0
        line += "; xi = [" + ", ".join(f"{float(x):.3g}" for x in cert["xi"]) + "]"
    for key in ("gamma", "hinf_norm", "gamma_over_gamma_star", "worst_hinf_norm"):
        if isinstance(cert.get(key), (int, float)) and not isinstance(cert.get(key), bool):
            line += f"; {key} = {cert[key]:.4g}"
    if chk:
        line += (f"; full model: spectral abscissa {chk['spectral_abscissa']:.4f}, least damping "
                 f"{chk['min_damping']:.4f}, inter-area {chk['interarea_f_hz']:.3f} Hz "
                 f"ζ={chk['interarea_zeta']:.4f}")
    return line


@app.command("design")
@_handled
def design_cmd(
    case: str = typer.Argument(..., help="built-in case name or case file path"),
    dyr: Optional[str] = typer.Option(None, "--dyr", help="PSS/E dynamic data for a .raw CASE"),
    method: str = typer.Option(..., "--method", "-m",
                               help="static | dynamic | h2hinf | homotopy | nbo | "
                                    "conventional | tune"),
    scenarios: Optional[str] = typer.Option(
        None, "--scenarios", help="design scenarios (static, dynamic, h2hinf, homotopy, tune: "
        "one controller for all, certified per scenario): base (default), sweep, or a "
        "list such as base,share=0.25,share=0.75/tie-out,outage=L7-8b"),
    starts: int = typer.Option(2, "--starts", help="tune: seeded starts "
                                "(the first from the 0.02 s lag seed)"),
    seed: int = typer.Option(0, "--seed", help="tune: random seed"),
    tw: Optional[float] = typer.Option(None, "--tw", help="tune, h2hinf: washout Tw (s), "
                                       "default 10 (tune), 1.4 (h2hinf)"),
    structure: str = typer.Option("pss1a", "--structure",
                                  help="tune: pss1a | lead-lag (one stage, lag --t2) | "
                                       "gain (fixed lead-lag 0.154/0.033 s)"),
    output: str = typer.Option(..., "-o", "--output", help="design JSON file to write"),
    xi_min: Optional[float] = typer.Option(None, "--xi-min", help="static: least ξ_i"),
    gain_bounds: Optional[str] = typer.Option("4,5", "--gain-bounds",
                                              help="static: κL,κQ (Table 5.1); 'none' to drop"),
    alpha: float = typer.Option(0.0, "--alpha", help="α-degree of stability"),
    sigma: Optional[float] = typer.Option(
        None, "--sigma", help="decay shift (1/s): every closed-loop eigenvalue left of "
        "-sigma (tune; static, dynamic, h2hinf: the alpha-degree of stability, replacing "
        "--alpha; homotopy: its damping shift, default 0.2)"),
    solver: Optional[str] = typer.Option(None, "--solver", help="cvxpy SDP solver name, or "
                                         "barrier (static, dynamic: the structured "
                                         "log-det barrier route)"),
    order: int = typer.Option(2, "--order", help="dynamic/homotopy: controller order"),
    t2: float = typer.Option(0.29, "--t2", help="h2hinf: the fixed lag T2 (s)"),
    t4: Optional[float] = typer.Option(None, "--t4", help="h2hinf: a second lead-lag stage "
                                       "with this fixed lag T4 (s)"),
    gamma: Optional[float] = typer.Option(None, "--gamma", help="h2hinf: H∞ bound γ; "
                                          "tune: bound on every scenario's ‖T_zw‖∞ (the "
                                          "H∞ term; default: reported, not bounded)"),
    gamma_factor: float = typer.Option(1.5, "--gamma-factor",
                                       help="homotopy: γ = factor × centralized optimum"),
    zeta_min: Optional[float] = typer.Option(
        None, "--zeta-min", help="homotopy: least damping ratio of every 0.05-4 Hz "
        "closed-loop mode (damping region; default 0.05, 0 = off); h2hinf: damping region "
        "over the design scenarios (multi-model form); tune: required worst-case damping "
        "(not certified below it); dynamic: a damping stage after Algorithm III (max-min "
        "damping, then the P-step of (5.35)); static: required worst-case damping on the "
        "full model, checked, not imposed (Algorithm I's LMIs have no damping region)"),
    load_share: Optional[float] = typer.Option(None, "--load-share"),
    outage: Optional[list[str]] = typer.Option(None, "--outage"),
    allow_uncertified: bool = typer.Option(False, "--allow-uncertified",
                                           help="write the design even if its certificate fails"),
    load_model: Optional[str] = _load_model_option(),
) -> None:
    """Design robust decentralized PSSs for CASE and write them to a design file."""
    from pssynth.assess.designs import METHODS, check_solver, run_design

    if method not in METHODS:
        raise OptionError(f"--method: expected one of {list(METHODS)}, got {method!r}",
                          field="method", value=method)
    check_output_file(output, "-o")
    check_solver(solver, "--solver")
    flags = DesignFlags(starts=starts, seed=seed, tw=tw, structure=structure, xi_min=xi_min,
                        gain_bounds=gain_bounds, alpha=alpha, sigma=sigma, solver=solver,
                        order=order, t2=t2, t4=t4, gamma=gamma, gamma_factor=gamma_factor,
                        zeta_min=zeta_min, allow_uncertified=allow_uncertified)
    opts = flags.options(method)          # before the case is read: a bad flag fails fast
    c, c_read = load_case_arg(case, load_share=load_share, outage=outage, dyr=dyr,
                              load_model=load_model, with_base=True)
    if scenarios is not None:
        from pssynth.assess.scenario_sets import parse_scenarios
        opts["scenarios"] = parse_scenarios(scenarios, c)
    with Console(stderr=True).status(f"designing ({method}) on {c.name} ..."):
        d = run_design(c, method, **opts)
    d = d.with_case_identity(c_read)        # checked by --design against the case as read
    d.save(output)
    _print_design(d, method, c.name, output)


def _design_log(entry: dict) -> None:
    """Print one progress record of a design iteration on stderr."""
    keys = [k for k in ("phase", "iteration", "iter", "outer", "lambda", "step",
                        "trace_XY", "objective", "cost", "gamma", "gamma_cl", "gamma_wc",
                        "worst_damping", "stage", "hinf_worst", "least_zeta",
                        "time_s") if k in entry]
    err = Console(stderr=True)
    err.print("  " + "  ".join(f"{k}={entry[k]:.6g}" if isinstance(entry[k], float)
                               else f"{k}={entry[k]}" for k in keys), highlight=False)


@dataclasses.dataclass(frozen=True)
class DesignFlags:
    """The method flags of ``pssynth design`` (each field the flag of the same name)."""

    starts: int = 2
    seed: int = 0
    tw: Optional[float] = None
    structure: str = "pss1a"
    xi_min: Optional[float] = None
    gain_bounds: Optional[str] = "4,5"
    alpha: float = 0.0
    sigma: Optional[float] = None
    solver: Optional[str] = None
    order: int = 2
    t2: float = 0.29
    t4: Optional[float] = None
    gamma: Optional[float] = None
    gamma_factor: float = 1.5
    zeta_min: Optional[float] = None
    allow_uncertified: bool = False

    def options(self, method: str) -> dict:
        """The keyword options of :func:`pssynth.assess.designs.run_design` for
        ``method`` (the flags a method does not read are ignored)."""
        if method in ("nbo", "conventional") and self.zeta_min is not None:
            raise OptionError(f"--zeta-min: the {method} method is a fixed baseline with no "
                              "damping requirement; judge its damping with `pssynth modes "
                              "CASE --design D.json`, or use --zeta-min with static, "
                              "dynamic, h2hinf, homotopy or tune", field="zeta_min",
                              value=self.zeta_min)
        if (str(self.solver or "").strip().upper() == "BARRIER"
                and method not in ("static", "dynamic")):
            raise OptionError(f"--solver barrier: the structured barrier route is for "
                              f"--method static and dynamic (Algorithms I-III), not "
                              f"{method}; leave --solver out or name a cvxpy solver",
                              field="solver", value=self.solver)
        opts = getattr(self, f"_{method}", dict)()
        if method in ("static", "dynamic", "h2hinf", "homotopy", "tune"):
            opts["require_certified"] = not self.allow_uncertified
        return opts

    def _static(self) -> dict:
        return dict(xi_min=self.xi_min, solver=self.solver, zeta_min=self.zeta_min,
                    alpha=self.alpha if self.sigma is None else self.sigma,
                    gain_bounds=None if (self.gain_bounds or "").lower() == "none"
                    else _parse_pair(self.gain_bounds, "--gain-bounds"))

    def _dynamic(self) -> dict:
        return dict(order=self.order, solver=self.solver, progress=_design_log,
                    zeta_min=self.zeta_min,
                    alpha=self.alpha if self.sigma is None else self.sigma)

    def _h2hinf(self) -> dict:
        opts = dict(t2_s=self.t2, gamma=self.gamma, progress=_design_log,
                    zeta_min=self.zeta_min, t4_s=self.t4,
                    alpha=self.alpha if self.sigma is None else self.sigma)
        if self.tw is not None:
            opts["tw_s"] = self.tw
        return opts

    def _homotopy(self) -> dict:
        opts = dict(order=self.order, gamma_factor=self.gamma_factor,
                    zeta_min=0.05 if self.zeta_min is None else self.zeta_min,
                    progress=_design_log)
        if self.sigma is not None:
            opts["sigma"] = self.sigma
        return opts

    def _tune(self) -> dict:
        if self.starts < 1:
            raise OptionError(f"--starts: expected a count >= 1, got {self.starts}",
                              field="starts", value=self.starts)
        if self.tw is not None and not self.tw > 0:
            raise OptionError(f"--tw: expected a positive washout time constant (s), got "
                              f"{self.tw}", field="tw", value=self.tw)
        if self.gamma is not None and not self.gamma > 0:
            raise OptionError(f"--gamma: expected a positive H∞ bound, got {self.gamma}",
                              field="gamma", value=self.gamma)
        opts = dict(starts=self.starts, seed=self.seed, zeta_min=self.zeta_min,
                    structure=self.structure, sigma=0.0 if self.sigma is None else self.sigma,
                    hinf_max=self.gamma)
        if self.structure == "lead-lag":
            opts["t2_s"] = self.t2
        if self.tw is not None:
            opts["tw_s"] = self.tw
        return opts


def _print_design(d, method: str, case_name: str, output: str) -> None:
    """The design's parameter table and certificate lines on stdout."""
    cert = d.certificate or {}
    t = Table(title=f"{method} design on {case_name} -> {output}")
    t.add_column("generator")
    keys = sorted({k for p in d.parameters.values() for k in p
                   if isinstance(p[k], (int, float)) and not isinstance(p[k], bool)})
    for k in keys:
        t.add_column(k, justify="right")
    for g, p in d.parameters.items():
        t.add_row(g, *[f"{p[k]:.4g}" if k in p else "" for k in keys])
    console.print(t)
    console.print(design_summary_line(cert), highlight=False)
    if cert.get("scenarios") and cert.get("binding_scenario") is not None:
        sk = cert.get("skipped_scenarios") or []
        console.print(f"over {len(cert['scenarios'])} scenarios (full model): worst-case "
                      f"least damping {cert['worst_min_damping']:.4f} at "
                      f"{cert['binding_scenario']} (open loop "
                      f"{cert['open_loop_worst_min_damping']:.4f} at "
                      f"{cert['open_loop_binding_scenario']})"
                      + (f"; skipped {len(sk)}: " + ", ".join(s[0] for s in sk) if sk else ""),
                      highlight=False)


@app.command("export")
@_handled
def export_cmd(
    design: str = typer.Argument(..., help="design JSON file"),
    fmt: str = typer.Option(..., "--format", help="dyr (PSS/E IEEEST records), json or "
                            "text (state space + transfer functions)"),
    out: str = typer.Option(..., "-o", "--output", help="file to write"),
    case: Optional[str] = typer.Option(None, "--case", help="case the design is for (needed "
                                       "by dyr: bus numbers and machine ids)"),
    dyr: Optional[str] = typer.Option(None, "--dyr", help="PSS/E dynamic data for a .raw "
                                      "CASE"),
    force_design: bool = _force_design_option(),
) -> None:
    """Write the PSS controllers of DESIGN as PSS/E dyr records, JSON or text."""
    from pssynth.assess.design import Design
    from pssynth.interop.export import export
    from pssynth.powersys.casefile import atomic_write_text

    if fmt not in ("dyr", "json", "text"):
        raise OptionError(f"--format: expected dyr, json or text, got {fmt!r}",
                          field="format", value=fmt)
    check_output_file(out, "-o")
    d = Design.load(design)
    c = None
    if case is not None:
        c = resolve_case_with_dyr(case, dyr)
        d.check_generators([g.name for g in c.generators])
        check_design_case(d, design, c, force_design)
    atomic_write_text(out, export(d, fmt, case=c))
    typer.echo(f"wrote {len(d.controllers)} controller(s) of design {d.name!r} as {fmt} to "
               f"{out}")


@app.command("reduce")
@_handled
def reduce_cmd(
    case: str = typer.Argument(..., help="built-in case name or case file path"),
    dyr: Optional[str] = typer.Option(None, "--dyr", help="PSS/E dynamic data for a .raw CASE"),
    keep: str = typer.Option(..., "--keep", help="areas or generators kept in full, "
                             "comma-separated (e.g. A, or G1,G2)"),
    order: Optional[int] = typer.Option(None, "--order", help="order of the reduced "
                                        "external model"),
    tol: Optional[float] = typer.Option(None, "--tol", help="instead of --order: the least "
                                        "order whose a priori H∞ error bound is below TOL"),
    method: str = typer.Option("truncate", "--method",
                               help="truncate (balanced) | spa (singular perturbation) | "
                               "hankel (optimal Hankel norm)"),
    output: Optional[str] = typer.Option(None, "-o", "--output",
                                         help="write the reduced linear model (JSON) here"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON summary"),
    load_model: Optional[str] = _load_model_option(),
) -> None:
    """Reduce the external part of CASE (Sec. 3.5) and report the accuracy over 0.1-10 Hz."""
    import math

    import numpy as np

    from pssynth.powersys import solve_power_flow
    from pssynth.powersys.casefile import atomic_write_text
    from pssynth.powersys.reduction import reduce_external

    if tol is not None and not (math.isfinite(tol) and tol > 0):
        raise OptionError(f"--tol: expected a positive H∞ error bound (e.g. 0.01), got "
                          f"{tol}", field="tol", value=tol)
    if order is not None and order < 1:
        raise OptionError(f"--order: expected a positive integer, got {order}",
                          field="order", value=order)
    check_output_file(output, "-o")
    c = load_case_arg(case, dyr=dyr, load_model=load_model)
    r = reduce_external(c, solve_power_flow(c), keep=[k.strip() for k in keep.split(",")],
                        order=order, tol=tol, method=method)
    summary = r.to_dict()
    if output:
        lin = r.reduced
        atomic_write_text(output, json.dumps({
            "format": "pssynth-linear-model", "version": 1, "case": c.name,
            "summary": summary, "A": np.asarray(lin.A).tolist(), "B": np.asarray(lin.B).tolist(),
            "C": np.asarray(lin.C).tolist(), "D": np.asarray(lin.D).tolist(),
            "state_names": list(lin.state_names), "input_names": list(lin.input_names),
            "output_names": list(lin.output_names)}, indent=1) + "\n")
    if as_json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
        return
    console.print(f"{c.name}: external part {summary['reduced_generators']} of order "
                  f"{r.order_full} reduced to {r.order_reduced} by {r.routine}", highlight=False)
    console.print(f"inter-area mode {r.interarea_f_hz_full:.4f} Hz (full) vs "
                  f"{r.interarea_f_hz_reduced:.4f} Hz (reduced); largest relative "
                  f"frequency-response error 0.1-10 Hz: {r.max_rel_fr_error:.4f}; "
                  f"a priori bound {r.error_bound}", highlight=False)
    console.print(f"electromechanical modes kept {len(r.modes_kept)}, lost "
                  f"{len(r.modes_lost)}", highlight=False)


# ---------------------------------------------------------------------- assessment

def _progress_tasks(label: str):
    """A rich progress bar over sweep tasks, driven by ``evaluate(progress=...)``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
        TimeElapsedColumn, TimeRemainingColumn

    err = Console(stderr=True)
    prog = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(),
                    TextColumn("{task.fields[last]}"), TimeElapsedColumn(),
                    TimeRemainingColumn(), console=err, transient=True,
                    disable=not err.is_terminal)   # a pipe gets the result lines only
    task = prog.add_task(label, total=None, last="")

    def cb(done: int, total: int, rec: dict) -> None:
        prog.update(task, completed=done, total=total,
                    last=f"{rec['scenario']} {rec['design']}: {rec['status']}")

    return prog, cb


def _topologies(text: str) -> list[str]:
    from pssynth.assess.scenarios import INTACT, TIE_OUT

    out = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in out if t not in (INTACT, TIE_OUT)]
    if bad or not out:
        raise OptionError(f"--topology: expected a comma list of 'intact' and 'tie-out', "
                          f"got {text!r}", field="topology", value=text)
    return out


def _status_table(result, title: str) -> Table:
    t = Table(title=title)
    t.add_column("design")
    for col in ("runs", "ok", "unstable", "failed", "least ζ (min over sweep)",
                "IN_Pg max", "IR_Pg median"):
        t.add_column(col, justify="right")
    tab = result.table
    for name in result.design_names:
        r = tab[tab["design"] == name]
        ok = r["status"].eq("ok")
        t.add_row(name, str(len(r)), str(int(ok.sum())),
                  str(int(r["status"].isin(("unstable", "unstable-transient")).sum())),
                  str(int((~r["status"].isin(("ok", "unstable", "unstable-transient")))
                          .sum())),
                  f"{r['min_damping'].min():.4f}", f"{r['IN_Pg'].max():.3f}",
                  f"{r['IR_Pg'].median():.3f}")
    return t


def _sweep_scenarios(case, sweep: str, topologies: list[str]):
    from pssynth.assess.scenarios import Disturbance, Scenario, standard_sweep

    if sweep == "load":
        return standard_sweep(case, topologies=topologies)
    if sweep == "none":
        d = Disturbance.standard(case)
        return [Scenario(disturbance=d, load_share=None, topology=t) for t in topologies]
    raise OptionError(f"--sweep: expected 'load' or 'none', got {sweep!r}", field="sweep",
                      value=sweep)


@app.command("assess")
@_handled
def assess_cmd(
    case: str = typer.Argument(..., help="built-in case name or case file path"),
    designs: Optional[list[str]] = typer.Argument(None, help="design JSON files"),
    output: str = typer.Option(..., "-o", "--output", help="results folder to write"),
    sweep: str = typer.Option("load", "--sweep", help="load: the 9-point load sweep; none: "
                              "the case's own operating point only"),
    topology: str = typer.Option("intact,tie-out", "--topology",
                                 help="comma list of intact, tie-out"),
    baseline: Optional[str] = typer.Option(None, "--baseline", help="design name in the "
                                           "denominator of IR (default nbo if given, else "
                                           "'no PSS')"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="Dask scheduler address (tcp://host:port)"),
    workers: int = typer.Option(2, "--workers", help="local worker processes"),
    t_end: Optional[float] = typer.Option(None, "--t-end", help="simulation length (s); "
                                          "default the case's study length"),
    step: float = typer.Option(0.01, "--step", help="integration step (s)"),
    force_design: bool = _force_design_option(),
    load_model: Optional[str] = _load_model_option(),
    trajectories: str = typer.Option("base", "--trajectories",
                                     help="runs whose trajectories are kept: base (the "
                                          "base point's), all (off the base point every "
                                          "0.05 s; the report draws every condition) or "
                                          "none"),
) -> None:
    """Assess designs over scenarios: modes, fault simulation, indices, IR and IN."""
    from pssynth.assess.folders import check_claimable
    from pssynth.assess.sweep import evaluate
    from pssynth.powersys.simulation import check_run_bounds

    if t_end is not None:
        check_run_bounds(t_end, step, names=("--t-end", "--step"), where="assess")
    c = load_case_arg(case, load_model=load_model)
    check_run_bounds(t_end if t_end is not None else c.study.t_end_s, step,
                     names=("--t-end", "--step"), where="assess")
    ds = [load_design_arg(p, c, force=force_design) for p in designs or []]
    scs = _sweep_scenarios(c, sweep, _topologies(topology))
    if workers < 1:
        raise OptionError(f"--workers: expected a positive number, got {workers}",
                          field="workers", value=workers)
    if trajectories not in ("all", "base", "none"):
        raise OptionError(f"--trajectories: expected all, base or none, got "
                          f"{trajectories!r}", field="trajectories", value=trajectories)
    check_claimable(output, what="results")  # before the run: refuse a foreign folder
    prog, cb = _progress_tasks("assessing")
    with prog:
        res = evaluate(c, ds, scs, t_end_s=t_end, step_s=step, baseline=baseline,
                       executor=scheduler or ("serial" if workers == 1 else "processes"),
                       workers=workers, progress=cb, keep_trajectories=trajectories,
                       trajectory_step_s=0.05)
    res.save(output)
    console.print(_status_table(res, f"{c.name}: {len(res.settings['scenarios'])} scenarios, "
                                f"{res.settings['wall_s']:.1f} s -> {output}"))
    if not res.table["status"].isin(("ok", "unstable", "unstable-transient")).any():
        raise PssynthError("no scenario could be simulated (see the reasons in "
                           f"{output}/results.csv)")


def _distinct_folders(results: str, output: str) -> None:
    """Refuse a report folder that is the results folder or holds it."""
    from pathlib import Path

    r, o = Path(results).resolve(), Path(output).resolve()
    if r == o or o in r.parents:
        raise OptionError(f"-o {output}: the report folder must not be the results folder "
                          f"{results} or hold it; give another folder (e.g. "
                          f"{Path(results).with_name(Path(results).resolve().name + '-report')})",
                          field="output", value=output)


@app.command("report")
@_handled
def report_cmd(
    results: str = typer.Argument(..., help="results folder written by 'pssynth assess'"),
    output: str = typer.Option(..., "-o", "--output", help="report folder to write"),
) -> None:
    """Write the HTML report (index.html + PNG figures) of saved sweep results.

    The results folder is checked against its manifest.json first (a folder of an
    interrupted run, or with a file changed since, is refused, naming the file); the
    report folder is claimed (the files of an earlier report there cleared, a foreign
    non-empty folder refused) and sealed by its own manifest.json.
    """
    from pssynth.assess.folders import claim_folder, seal_folder
    from pssynth.assess.report import write_report
    from pssynth.assess.sweep import SweepResult

    _distinct_folders(results, output)
    SweepResult.load(results)                # validated before the report folder is touched
    claim_folder(output, what="report")
    with Console(stderr=True).status("writing the report ..."):
        path = write_report(results, output)
    seal_folder(output, what="report")
    console.print(f"report: {path}\nsummary: {path.parent / 'summary.json'}", highlight=False)


@app.command("demo")
@_handled
def demo_cmd(
    output: str = typer.Option("pssynth-demo", "-o", "--output", help="folder to write"),
    quick: bool = typer.Option(False, "--quick", help="a fast smoke run (see the notes)"),
    workers: int = typer.Option(2, "--workers", help="local worker processes"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="Dask scheduler address"),
) -> None:
    """The dissertation's workflow on the built-in cases: designs, baselines, sweep, report.

    two-area: the static LMI design (Sec. 5.2); two-area-weak: the dynamic (5.3), H2/H∞
    (5.4) and homotopy (5.5) designs; on both the baselines no PSS, NBO (App. B) and the
    conventional residue PSS; then the standard sweep (9 load shares × intact / tie-out,
    base point added) and the report. A design that fails is listed with its reason.

    --quick: load shares 0.25 and 0.75 only (× intact / tie-out, plus the base point),
    8 s simulations, NBO limited to 2 iterations on 5 s simulations.
    """
    from pssynth.assess.demo import run_demo

    err = Console(stderr=True)

    def say(msg: str) -> None:
        err.print(msg, highlight=False)

    summary = run_demo(output, quick=quick, workers=workers, scheduler=scheduler, log=say,
                       progress_factory=_progress_tasks)
    t = Table(title=f"pssynth demo -> {summary['index']} ({summary['wall_s']:.0f} s)")
    for col in ("case", "design", "status", "time (s)", "note"):
        t.add_column(col)
    for row in summary["designs"]:
        t.add_row(row["case"], row["design"], row["status"], f"{row['time_s']:.1f}",
                  row["note"][:90])
    console.print(t)
    for line in summary.get("verdict", []):
        console.print(line, highlight=False)
    console.print(f"report: {summary['index']}", highlight=False)


def main() -> None:  # pragma: no cover - entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    app()
