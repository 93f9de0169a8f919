"""The ``pssynth`` command line: a thin layer over the public API.

Exit codes: 0 success; 1 a run that failed (no convergence, infeasible design, failed
certificate); 2 bad input (usage, unreadable or invalid case file). Every failure
prints one line on stderr saying what was expected, what was found and what to try.
"""

from __future__ import annotations

import functools
import json
import sys
from typing import Callable, Optional

import typer
from rich.console import Console
from rich.table import Table

from pssynth.errors import CaseDataError, PssynthError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Robust decentralized power system stabilizer synthesis.")
console = Console()


def _fail_line(exc: BaseException) -> None:
    """Print the failure as exactly one line on stderr."""
    text = " ".join(str(exc).split())
    typer.echo(f"error: {text}", err=True)


def _handled(fn: Callable) -> Callable:
    """Map pssynth errors to one clear line and the documented exit code."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except CaseDataError as exc:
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
    c, report = cases.load_with_report(case, dyr=dyr)
    notes = report.by_action("substituted", "refused")
    if notes:
        typer.echo(f"warning: {report.source}: {len(report.substituted)} record(s) "
                   f"substituted, {len(report.refused)} refused", err=True)
    for e in notes[:max_lines]:
        typer.echo(f"warning: {e.where}: {e.record}: {e.action}: {e.detail}", err=True)
    if len(notes) > max_lines:
        typer.echo(f"warning: ... and {len(notes) - max_lines} more", err=True)
    return c


def load_case_arg(case: str, *, load_share: Optional[float] = None,
                  outage: Optional[list[str]] = None, dyr: Optional[str] = None):
    """Resolve a CASE argument (built-in name or file) and apply the variant options."""
    from pssynth import cases

    c = resolve_case_with_dyr(case, dyr)
    if load_share is not None:
        c = cases.with_load_share(c, load_share)
    for br in outage or []:
        if br == "tie":
            c = cases.with_tie_circuit_out(c)
        else:
            c = cases.with_branch_out(c, br)
    return c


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
) -> None:
    """Solve the power flow of CASE and print the bus table."""
    from pssynth.powersys.powerflow import solve_power_flow

    c = load_case_arg(case, load_share=load_share, outage=outage, dyr=dyr)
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


def main() -> None:  # pragma: no cover - entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    app()
