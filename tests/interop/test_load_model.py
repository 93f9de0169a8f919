"""Load model of the dynamics (``--load-model``, :func:`pssynth.cases.with_load_model`,
``study.load_model``) and ANDES's PQ conversion on the same PSS/E files.

ANDES 2.0 runs the power flow with constant-power PQ loads and converts them in TDS/EIG
by ``PQ.config`` (``p2p, p2i, p2z``; ``q2q, q2i, q2z``; default constant impedance).
Tolerance on the electromechanical modes of ``kundur.raw + kundur_full.dyr``: 0.5 % in
frequency, 0.005 in ζ (measured: 0.01 % and 5e-5, see ``docs/validation.md``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from pssynth import cases
from pssynth.cli import app
from pssynth.errors import CaseDataError
from pssynth.interop import load_any
from pssynth.powersys import initialize, solve_power_flow
from pssynth.powersys.case import LoadModel, parse_load_model
from pssynth.powersys.casefile import dumps_case, load_case
from pssynth.powersys.linearize import linearize_equilibrium

runner = CliRunner()
F_REL_TOL = 0.005
ZETA_TOL = 0.005


# ------------------------------------------------------------------ parsing
@pytest.mark.parametrize("text, p, q", [
    ("power", (1, 0, 0), (1, 0, 0)), ("Current", (0, 1, 0), (0, 1, 0)),
    ("impedance", (0, 0, 1), (0, 0, 1)),
    ("p=0,0,1;q=0,0,1", (0, 0, 1), (0, 0, 1)),
    ("q=0.2,0.3,0.5 p=0.5,0.3,0.2", (0.5, 0.3, 0.2), (0.2, 0.3, 0.5)),
])
def test_parse_load_model(text, p, q):
    lm = parse_load_model(text)
    assert lm.p == p and lm.q == q
    assert parse_load_model(lm.spec) == lm          # the canonical text reads back


@pytest.mark.parametrize("text", ["", "zip", "p=0,0,1", "p=1,0,0;q=1,0", "p=0.5,0.6,0;q=1,0,0",
                                  "p=-1,1,1;q=1,0,0", "p=1,0,0;p=1,0,0", "p=a,b,c;q=1,0,0",
                                  "p=nan,0,1;q=1,0,0"])
def test_parse_load_model_refuses(text):
    with pytest.raises(CaseDataError, match="load model"):
        parse_load_model(text)


def test_with_load_model_sets_shares_keeps_power_flow_and_round_trips(tmp_path):
    c = cases.load("two-area")
    lm = LoadModel((0.5, 0.3, 0.2), (0.2, 0.3, 0.5))
    c2 = cases.with_load_model(c, lm)
    assert all((ld.p_p, ld.p_i, ld.p_z, ld.q_p, ld.q_i, ld.q_z) == (*lm.p, *lm.q)
               for ld in c2.loads)
    assert [ld.p_mw for ld in c2.loads] == [ld.p_mw for ld in c.loads]
    assert c2.study.load_model == "p=0.5,0.3,0.2;q=0.2,0.3,0.5"
    a, b = solve_power_flow(c), solve_power_flow(c2)
    assert np.max(np.abs(a.v_pu - b.v_pu)) < 1e-12     # shares refer to the PF voltage
    path = tmp_path / "c.toml"
    path.write_text(dumps_case(c2))
    assert load_case(path) == c2                          # exact round trip
    # the case file's study.load_model converts the loads when the file is read
    text = dumps_case(c).replace("[study]\n", '[study]\nload_model = "power"\n', 1)
    path.write_text(text)
    c3 = load_case(path)
    assert all(ld.p_p == 1.0 and ld.q_p == 1.0 for ld in c3.loads)
    path.write_text(text.replace('"power"', '"zip"'))
    with pytest.raises(CaseDataError, match="study.*load model"):
        load_case(path)


def test_load_model_changes_the_dynamics_only():
    """Constant power against constant impedance: the same power flow, other modes."""
    c = cases.load("two-area")
    lams = []
    for name in ("power", "impedance"):
        cc = cases.with_load_model(c, name)
        lin = linearize_equilibrium(initialize(cc, solve_power_flow(cc)))
        lams.append(np.sort_complex(np.linalg.eigvals(lin.A)))
    assert np.max(np.abs(lams[0] - lams[1])) > 1e-3


@pytest.mark.parametrize("cmd", ["powerflow", "simulate", "cct", "modes", "design", "assess",
                                 "reduce"])
def test_cli_bad_load_model_exits_2_with_one_line(cmd):
    extra = {"cct": ["--bus", "8"], "design": ["-m", "nbo", "-o", "x.json"],
             "assess": ["-o", "res"], "reduce": ["--keep", "A"]}.get(cmd, [])
    r = runner.invoke(app, [cmd, "two-area", *extra, "--load-model", "p=1,0,0"])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: --load-model: load model")


# ------------------------------------------------------------------ against ANDES
def _andes_em_modes(raw, dyr, lm: LoadModel | None = None):
    from tests.interop import andes_runs as ar

    andes = ar.quiet_andes()
    ss = andes.load(str(raw), addfile=str(dyr), setup=False, no_output=True,
                    default_config=True)
    ss.setup()
    if lm is not None:
        for k, v in zip(("p2p", "p2i", "p2z"), lm.p):
            setattr(ss.PQ.config, k, v)
        for k, v in zip(("q2q", "q2i", "q2z"), lm.q):
            setattr(ss.PQ.config, k, v)
    ss.PFlow.config.tol = 1e-12
    ss.PFlow.run()
    m = ar.andes_modes(ss)
    return [m.eigenvalues[i] for i in ar.electromechanical(m, ar.andes_is_mech)]


def _pssynth_em_modes(case):
    from tests.interop import andes_runs as ar

    lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
    m = ar.matrix_modes(lin.A, lin.state_names)
    return [m.eigenvalues[i] for i in ar.electromechanical(m, ar.pssynth_is_mech)]


def _assert_close(la, lp):
    assert len(la) == len(lp) > 0
    for a, p in zip(la, lp):
        assert abs(p.imag - a.imag) / a.imag < F_REL_TOL, (a, p)
        assert abs(-p.real / abs(p) + a.real / abs(a)) < ZETA_TOL, (a, p)


def test_cli_modes_impedance_matches_andes_on_kundur_raw_dyr(kundur_raw, kundur_dyr):
    """``pssynth modes kundur.raw --dyr kundur_full.dyr --load-model impedance`` against
    ANDES's EIG on the same files (its default PQ conversion)."""
    r = runner.invoke(app, ["modes", str(kundur_raw), "--dyr", str(kundur_dyr),
                            "--load-model", "impedance", "--json"])
    assert r.exit_code == 0, r.output
    recs = json.loads(r.stdout[r.stdout.index("["):])
    em = sorted((complex(x["real"], x["imag"]) for x in recs
                 if x["kind"] in ("inter-area", "local")), key=lambda z: z.imag)
    _assert_close(_andes_em_modes(kundur_raw, kundur_dyr), em)


def test_split_load_model_matches_andes_pq_config(kundur_raw, kundur_dyr):
    """A mixed model, the same shares given to ANDES's ``PQ.config``."""
    lm = LoadModel((0.3, 0.3, 0.4), (0.2, 0.2, 0.6))
    case, _ = load_any(kundur_raw, dyr=kundur_dyr)
    _assert_close(_andes_em_modes(kundur_raw, kundur_dyr, lm),
                  _pssynth_em_modes(cases.with_load_model(case, lm.spec)))
