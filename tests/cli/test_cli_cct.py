"""CLI: loss of synchronism in 'simulate' (exit 1 unless allowed) and 'pssynth cct'."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from pssynth.cli import app

runner = CliRunner()


def test_simulate_150ms_is_in_synchronism_exit_0():
    r = runner.invoke(app, ["simulate", "two-area", "--t-end", "5"])
    assert r.exit_code == 0, r.output
    assert "in synchronism" in " ".join(r.output.split())


def test_simulate_long_fault_exits_1_lost_synchronism(tmp_path):
    csv = tmp_path / "run.csv"
    r = runner.invoke(app, ["simulate", "two-area", "--fault", "6:1.0:0.8", "--t-end", "5",
                            "--csv", str(csv)])
    assert r.exit_code == 1, r.output
    err = [ln for ln in r.output.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "lost synchronism" in err[0] and "centre of inertia" in err[0]
    assert csv.exists()                       # the run's record is written all the same
    r = runner.invoke(app, ["simulate", "two-area", "--fault", "6:1.0:0.8", "--t-end", "5",
                            "--allow-loss-of-synchronism"])
    assert r.exit_code == 0 and "LOST SYNCHRONISM" in r.output


def test_simulate_bad_sync_limit_exits_2():
    r = runner.invoke(app, ["simulate", "two-area", "--t-end", "2", "--sync-limit", "-5"])
    assert r.exit_code == 2 and "sync limit" in r.output


def test_cct_two_area_bus_6():
    r = runner.invoke(app, ["cct", "two-area", "--bus", "6", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert 0.45 <= d["stable_s"] < d["unstable_s"] <= 0.5
    assert d["unstable_s"] - d["stable_s"] <= 0.005
    r = runner.invoke(app, ["cct", "two-area", "--bus", "6", "--tol", "0.05"])
    assert r.exit_code == 0 and "critical clearing time" in r.output


def test_cct_bad_input_exits_2():
    r = runner.invoke(app, ["cct", "two-area", "--bus", "99"])
    assert r.exit_code == 2 and "unknown bus 99" in r.output
    r = runner.invoke(app, ["cct", "two-area", "--bus", "6", "--max", "1e9"])
    assert r.exit_code == 2 and r.output.count("\n") == 1
