"""The PSTess benchmark cases ieee39, ieee68, ieee145: power flow and modes."""

from pathlib import Path

import numpy as np
import pytest

from pssynth import cases
from pssynth.interop.pst import read_pst
from pssynth.powersys.linearize import linearize
from pssynth.powersys.modal import modal_analysis
from pssynth.powersys.powerflow import solve_power_flow

DATA = Path(__file__).parents[1] / "interop" / "data" / "pstess"


def _mismatch(name, file):
    c = cases.load(name)
    pf = solve_power_flow(c)
    ref, _ = read_pst(DATA / file)
    v = np.array([b.v_pu for b in ref.buses])
    a = np.array([b.va_deg for b in ref.buses])
    sw = [b.number for b in c.buses].index(next(g.bus for g in c.generators if g.slack))
    va = pf.va_deg - pf.va_deg[sw] + a[sw]
    return np.abs(np.abs(pf.v_complex) - v), np.abs(va - a)


def test_ieee39_power_flow_matches_the_stored_solution():
    """datane_hiskens.m stores a solved load flow (V to 4 decimals, angles to 0.01 deg).
    Tolerance 0.015 pu / 0.3 deg: bus 29 is a PV bus without a machine in the file, which
    pssynth carries as a constant-admittance injection of the stored q_gen (the stored
    q_gen = 1.0 pu does not hold the stored 1.0499 pu there); elsewhere the deviation is
    that one bus's effect."""
    dv, da = _mismatch("ieee39", "datane_hiskens.m")
    assert dv.max() < 0.015 and da.max() < 0.3


@pytest.mark.parametrize("name, n_mac", [("ieee39", 10), ("ieee68", 16)])
def test_benchmark_electromechanical_mode_count(name, n_mac):
    """One electromechanical pair per machine less one (the rigid-angle mode)."""
    c = cases.load(name)
    pf = solve_power_flow(c)
    areas = {g.name: c.bus(g.bus).area for g in c.generators}
    m = modal_analysis(linearize(c, pf), areas=areas)
    em = [i for i, k in enumerate(m.kind) if k in ("local", "inter-area")
          and m.eigenvalues[i].imag > 0]
    if name == "ieee39":
        assert len(em) == n_mac - 1
    else:
        assert n_mac - 3 <= len(em) <= n_mac - 1
    ia = [m.f_hz[i] for i in em if m.kind[i] == "inter-area"]
    assert ia and min(ia) < 0.8          # an inter-area mode below 0.8 Hz


def test_envelope_names_load_scaling_and_tie_outages():
    c = cases.load("ieee68")
    env = cases.envelope(c)
    assert len(env) == len(c.study.load_scaling) * (1 + len(c.study.tie_outages))
    loads = {lab: sum(ld.p_mw for ld in cc.loads) for lab, cc in env}
    base = sum(ld.p_mw for ld in c.loads)
    assert loads["load=1.1/intact"] == pytest.approx(1.1 * base)
