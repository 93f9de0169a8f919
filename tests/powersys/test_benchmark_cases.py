"""The PSTess benchmark cases ieee39, ieee68, ieee145: power flow and modes."""

from pathlib import Path

import numpy as np
import pytest

from pssynth import cases
from pssynth.interop._mfile import eval_number, parse_mfile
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


def _pst_network(file):
    """The file's bus matrix and its admittance matrix built here from the raw ``bus`` and
    ``line`` rows with PST's y_sparse conventions (tap = column 6 on the from bus, 0 = none,
    shift column 7, half charging at each end with the from end scaled by 1/tap^2, bus G
    and B shunts), independently of the importer."""
    mats, _ = parse_mfile((DATA / file).read_text(encoding="latin-1"), file=file)
    bus = np.array([[eval_number(e) for e in r] for _, r in mats["bus"].rows])
    k = {int(b): i for i, b in enumerate(bus[:, 0])}
    Y = np.zeros((len(bus), len(bus)), complex)
    for _, r in mats["line"].rows:
        f, t = k[int(eval_number(r[0]))], k[int(eval_number(r[1]))]
        rr, x, b, tap, ph = (eval_number(e) for e in r[2:7])
        y = 1 / complex(rr, x)
        a = np.exp(-1j * np.radians(ph)) / (tap if tap else 1.0)
        Y[f, f] += abs(a) ** 2 * (y + 0.5j * b)
        Y[t, t] += y + 0.5j * b
        Y[f, t] -= a * y
        Y[t, f] -= np.conj(a) * y
    Y[np.diag_indices(len(bus))] += bus[:, 7] + 1j * bus[:, 8]
    return bus, Y


def test_ieee145_power_flow_solves_the_files_equations_not_its_stored_solution():
    """data50m.m's stored voltages are not a solution of its own bus and line data, so
    no importer can match them (docs/benchmark_systems.md). Checked here: (1) the case's
    network equals PST's y_sparse network of the raw rows (1e-9 relative); (2) pssynth's
    solution balances the file's p_gen/p_load/q_load with that network at every bus PST
    balances (P at PV and PQ buses, Q at PQ buses) to 1e-7 pu; (3) the stored solution
    leaves, with the same network and data, a P imbalance above 40 pu at bus 141 and
    above 50 pu summed over the PV/PQ buses, and at bus 68 (stored 1.2086 pu) 0.5 pu P
    and 1.1 pu Q: the 0.39 pu / 47.6 deg deviations are the stored solution's."""
    c = cases.load("ieee145")
    bus, Y = _pst_network("data50m.m")
    pos = {int(n): i for i, n in enumerate(bus[:, 0])}
    order = [pos[b.number] for b in c.buses]
    Yc = c.ybus().toarray()
    assert np.abs(Yc - Y[np.ix_(order, order)]).max() < 1e-9 * np.abs(Y).max()
    pf = solve_power_flow(c)
    V = np.zeros(len(bus), complex)
    V[order] = pf.v_complex
    pv_pq, pq = bus[:, 9] != 1, bus[:, 9] == 3

    def residual(V):
        S = V * np.conj(Y @ V)
        return S.real - (bus[:, 3] - bus[:, 5]), S.imag - (bus[:, 4] - bus[:, 6])

    dp, dq = residual(V)
    assert np.abs(dp[pv_pq]).max() < 1e-7 and np.abs(dq[pq]).max() < 1e-7
    np.testing.assert_allclose(np.abs(V)[bus[:, 9] != 3], bus[bus[:, 9] != 3, 1], atol=1e-12)
    dp, dq = residual(bus[:, 1] * np.exp(1j * np.radians(bus[:, 2])))
    assert dp[pos[141]] > 40 and dp[pv_pq].sum() > 50
    assert abs(dp[pos[68]]) > 0.5 and abs(dq[pos[68]]) > 1.0


def test_ieee39_power_flow_matches_the_stored_solution():
    """datane_hiskens.m stores a solved load flow (V to 4 decimals, angles to 0.01 deg).
    Bus 29 is a PV bus without a machine: it holds its stored 1.0499 pu as in PST's
    loadflow (the solved injection becomes its constant admittance, as PST's red_ybus
    folds it into the load). Tolerance 1e-4 pu / 0.01 deg: twice the rounding of the
    stored values (5e-5 pu, 0.005 deg)."""
    dv, da = _mismatch("ieee39", "datane_hiskens.m")
    assert dv.max() < 1e-4 and da.max() < 0.01
    c = cases.load("ieee39")
    pf = solve_power_flow(c)
    assert pf.v_pu[c.bus_index[29]] == pytest.approx(1.0499, abs=1e-9)


@pytest.mark.parametrize("name, n_mac", [("ieee39", 10), ("ieee68", 16), ("ieee145", 50)])
def test_benchmark_electromechanical_mode_count(name, n_mac):
    """One electromechanical pair per machine less one (the rigid-angle mode), each with
    two opposing groups. ieee68's 1.78 Hz mode is G1 alone against the system (G8's speed
    14 % of G1's, every other below 5 %): it counts, with G8 as the opposing group."""
    c = cases.load(name)
    pf = solve_power_flow(c)
    areas = {g.name: c.bus(g.bus).area for g in c.generators}
    m = modal_analysis(linearize(c, pf), areas=areas)
    em = [i for i, k in enumerate(m.kind) if k in ("local", "inter-area")
          and m.eigenvalues[i].imag > 0]
    assert len(em) == n_mac - 1
    assert all(m.groups[i][0] and m.groups[i][1] for i in em)
    ia = [m.f_hz[i] for i in em if m.kind[i] == "inter-area"]
    assert ia and min(ia) < 0.8          # an inter-area mode below 0.8 Hz
    if name == "ieee68":
        g1 = [i for i in em if m.groups[i][0] == ("G1",) and 1.7 < m.f_hz[i] < 1.85]
        assert len(g1) == 1 and m.groups[g1[0]][1] == ("G8",)


def test_envelope_names_load_scaling_and_tie_outages():
    c = cases.load("ieee68")
    env = cases.envelope(c)
    assert len(env) == len(c.study.load_scaling) * (1 + len(c.study.tie_outages))
    loads = {lab: sum(ld.p_mw for ld in cc.loads) for lab, cc in env}
    base = sum(ld.p_mw for ld in c.loads)
    assert loads["load=1.1/intact"] == pytest.approx(1.1 * base)


# ----------------------------------------------- modes against PST's own linearization
#: PST 3.0's svm_mgen run under GNU Octave on copies of the PSTess files changed to
#: pssynth's modelling choices (header of the file; tools/pst_reference/README.md).
PST_MODES = Path(__file__).parent / "data" / "pst_svm_mgen_modes.csv"


def _pst_reference(name, variant):
    import csv
    lines = [s for s in PST_MODES.read_text(encoding="utf-8").splitlines()
             if not s.startswith("#")]
    rows = [r for r in csv.DictReader(lines) if r["case"] == name
            and r["variant"] == variant]
    em = np.array([complex(float(r["real"]), float(r["imag"])) for r in rows
                   if r["kind"] == "em"])
    top = next(float(r["real"]) for r in rows if r["kind"] == "max_real")
    return em, top


def _without_saturation(c):
    """The case with GENROU's S(1.0) = S(1.2) = 0 (PSTess's mac_sub computes none)."""
    from dataclasses import replace
    gens = tuple(replace(g, machine=replace(g.machine, params=dict(g.machine.params)
                                            | {"s10": 0.0, "s12": 0.0}))
                 for g in c.generators)
    return replace(c, generators=gens)


def _pssynth_modes(c):
    pf = solve_power_flow(c, tol=1e-12)
    m = modal_analysis(linearize(c, pf))
    em = np.array([m.eigenvalues[i] for i, k in enumerate(m.kind)
                   if k in ("local", "inter-area") and m.eigenvalues[i].imag > 0])
    lam = m.eigenvalues
    return em, lam[np.abs(lam) > 1e-3].real.max()


def _paired(a, b):
    """a[i] with its nearest partner in b (one-to-one, least total distance)."""
    from scipy.optimize import linear_sum_assignment
    r, k = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return a[r], b[k]


@pytest.mark.parametrize("name", ["ieee68", "ieee39"])
def test_benchmark_modes_match_pst_svm_mgen(name):
    """Issue 19's fidelity target: every electromechanical mode of the built-in case
    within 0.1 % in frequency and 0.001 in ζ of PST 3.0's svm_mgen on the same model
    (measured: 0.001 % and 1e-5), the largest real part (the unstable G9 mode) within
    1e-3 1/s. Same model: the case without saturation (PST's run has none either); on the
    PST side the PSS and induction-motor rows dropped and, for ieee39, x_l, G10's x'_q
    and the ST3 exciters as pssynth's import has them (docs/benchmark_systems.md)."""
    em, top = _pssynth_modes(_without_saturation(cases.load(name)))
    ref, ref_top = _pst_reference(name, "matched")
    assert len(em) == len(ref) == {"ieee68": 15, "ieee39": 9}[name]
    a, b = _paired(em, ref)
    f_a, f_b = a.imag / (2 * np.pi), b.imag / (2 * np.pi)
    assert np.all(np.abs(f_a - f_b) / f_b < 1e-3)
    assert np.all(np.abs(-a.real / np.abs(a) + b.real / np.abs(b)) < 1e-3)
    assert abs(top - ref_top) < 1e-3


def test_pst_reference_variants_separate_the_model_differences():
    """What each remaining model difference does to PST's own modes (the reference file's
    variants against its matched run; docs/benchmark_systems.md): PST 3.0's saturation
    moves them 0.12 % / 0.002 at most, the ST3's supply-voltage term (E_fd = V_R·K_P·V_t,
    which pssynth's st1a equivalent leaves out) 0.9 % / 0.008, the file's x_l ≥ x"_d
    0.6 % / 0.004, G10's x'_q = 0.096 G10's mode from 1.14 to 1.73 Hz."""
    def shift(name, variant):
        a, b = _paired(*(_pst_reference(name, v)[0] for v in ("matched", variant)))
        return (np.abs(a.imag - b.imag) / a.imag).max(), \
            np.abs(a.real / np.abs(a) - b.real / np.abs(b)).max()

    for name in ("ieee68", "ieee39"):
        df, dz = shift(name, "pst_saturation")
        assert df < 1.5e-3 and dz < 2.5e-3
    df, dz = shift("ieee39", "st3")
    assert 5e-3 < df < 1.2e-2 and 5e-3 < dz < 1e-2
    df, dz = shift("ieee39", "file_xl")
    assert 3e-3 < df < 8e-3 and 2e-3 < dz < 5e-3
    g10 = [_pst_reference("ieee39", v)[0][k] for v, k in (("matched", 4), ("file_xq", 8))]
    assert np.allclose(np.array(g10).imag / (2 * np.pi), [1.139, 1.731], atol=1e-3)
