"""Device kernels, assembly and initialisation: analytic Jacobians, equilibrium."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from pssynth import cases
from pssynth.errors import CaseDataError
from pssynth.powersys import PssController, initialize, solve_power_flow
from pssynth.powersys.case import Device, Load
from pssynth.powersys.models.machine import _quadratic_saturation

from tests.powersys.dyn_helpers import case_pf, model_variants


def _mixed_case():
    """The two-area case with every other model in use (a Jacobian/initialisation oracle).

    G1 GENROU with quadratic saturation + ST1A (TR, TA, TB/TC > 0) + TGOV1; G2 5th order
    + DC1A with TR > 0 and fixed KE + thermal governor; G3 GENROU exponential saturation +
    no governor; G4 classical, no exciter; ZIP loads with all three shares; a lead-lag PSS.
    """
    c = cases.load("two-area")
    kd = cases.load("kundur").generators[0].machine.values
    g1, g2, g3, g4 = c.generators
    genrou = {k: v for k, v in kd.items() if k not in ("sat_a", "sat_b", "psi_t1")}
    g1 = replace(g1, machine=Device("machine", "genrou", {**genrou, "h_s": 3.5, "s10": 0.05,
                                                          "s12": 0.3, "xq_pp": 0.27}),
                 exciter=Device("exciter", "st1a", {"tr_s": 0.02, "ka": 50.0, "ta_s": 0.05,
                                                    "tb_s": 2.0, "tc_s": 1.0}),
                 governor=Device("governor", "tgov1", {"r_pu": 0.05, "t1_s": 0.5, "t2_s": 1.0,
                                                       "t3_s": 5.0, "dt_pu": 0.5}))
    g2 = replace(g2, exciter=Device("exciter", "dc1a", {**dict(g2.exciter.params),
                                                        "tr_s": 0.02, "ke_computed": 0.0,
                                                        "ke": 1.0, "vr_max_pu": 9.0,
                                                        "vr_min_pu": -9.0}),
                 pss=Device("pss", "leadlag", {"tw_s": 3.0, "k_pu": 10.0, "t1_s": 0.2,
                                               "t2_s": 0.05, "t3_s": 0.1, "t4_s": 0.03,
                                               "vs_max_pu": 0.1, "vs_min_pu": -0.1}))
    g3 = replace(g3, machine=Device("machine", "genrou", {**kd, "h_s": 3.5}),
                 governor=Device("governor", "none", {}))
    g4 = replace(g4, machine=Device("machine", "classical", {"h_s": 3.5, "xd_p": 0.36,
                                                             "ra_pu": 0.002, "d_pu": 2.0}),
                 exciter=Device("exciter", "none", {}))
    loads = (replace(c.loads[0], p_z=0.2, p_i=0.3, p_p=0.5, q_z=0.5, q_i=0.0, q_p=0.5),
             replace(c.loads[1], p_z=0.0, p_i=1.0, p_p=0.0, q_z=1.0, q_i=0.0, q_p=0.0))
    return replace(c, name="mixed", generators=(g1, g2, g3, g4), loads=loads)


def _fd_jacobian(model, w, h=1e-6):
    J = np.zeros((model.n, len(w)))
    for k in range(len(w)):
        d = h * max(1.0, abs(w[k]))
        wp, wm = w.copy(), w.copy()
        wp[k] += d
        wm[k] -= d
        J[:, k] = (model.residual(wp) - model.residual(wm)) / (2 * d)
    return J


@pytest.mark.parametrize("name", ["two-area", "two-area-weak", "kundur", "kundur-manual",
                                  "mixed"])
def test_equilibrium_residuals_below_1e_8(name):
    c = _mixed_case() if name == "mixed" else case_pf(name)[0]
    eq = initialize(c, solve_power_flow(c))
    assert eq.f_max < 1e-8 and eq.g_max < 1e-8
    # the machines run at synchronous speed and the PSS slots are at rest
    for g in eq.model.generators:
        assert eq.value(f"{g}.omega") == 1.0


@pytest.mark.parametrize("name", ["two-area", "kundur", "mixed"])
def test_analytic_jacobian_matches_finite_differences(name):
    c = _mixed_case() if name == "mixed" else case_pf(name)[0]
    eq = initialize(c, solve_power_flow(c))
    m = eq.model
    rng = np.random.default_rng(1)
    # away from the equilibrium (so that no term vanishes by accident), and with the
    # loads above their 0.7 pu threshold
    w = np.array(eq.w0) + rng.normal(scale=0.03, size=len(eq.w0))
    J = m.jacobian(w).toarray()
    Jfd = _fd_jacobian(m, w)
    rel = np.abs(J - Jfd) / np.maximum(1.0, np.abs(Jfd))
    k = np.unravel_index(np.argmax(rel), rel.shape)
    assert rel.max() < 1e-6, (m.names[k[0]], m.names[k[1]], J[k], Jfd[k])


def test_frozen_variables_residual_and_jacobian():
    c = _mixed_case()
    eq = initialize(c, solve_power_flow(c))
    m = eq.model
    rng = np.random.default_rng(2)
    w = np.array(eq.w0) + rng.normal(scale=0.03, size=len(eq.w0))
    idx = m.idx("G2.exc.vr", "G2.exc.efd", "G2.pss.xw", "G2.pss.vs", "G1.gov.tm")
    fm = m.with_frozen(idx, eq.w0)
    F = fm.residual(w)
    for k in idx:                      # states hold (F = 0), algebraics keep their value
        want = 0.0 if k < m.nx else w[k] - eq.w0[k]
        assert F[k] == pytest.approx(want, abs=1e-15), m.names[k]
    rest = np.setdiff1d(np.arange(m.n), idx)
    np.testing.assert_array_equal(F[rest], m.residual(w)[rest])
    J = fm.jacobian(w).toarray()
    Jfd = _fd_jacobian(fm, w)
    assert np.max(np.abs(J - Jfd) / np.maximum(1.0, np.abs(Jfd))) < 1e-6


def test_dae_model_pickles_and_evaluates_alike():
    import pickle

    c = _mixed_case()
    eq = initialize(c, solve_power_flow(c))
    m2 = pickle.loads(pickle.dumps(eq.model))
    np.testing.assert_array_equal(m2.residual(eq.w0), eq.model.residual(eq.w0))
    assert (m2.jacobian(eq.w0) != eq.model.jacobian(eq.w0)).nnz == 0
    with pytest.raises(TypeError):
        m2.index["x"] = 0


def test_jacobian_blocks_partition_the_full_jacobian():
    c, pf = case_pf("two-area")
    eq = initialize(c, pf)
    m = eq.model
    J = m.jacobian(eq.w0).toarray()
    b = m.jacobian_blocks(eq.w0)
    nx, n = m.nx, m.n
    np.testing.assert_array_equal(b.fx.toarray(), J[:nx, :nx])
    np.testing.assert_array_equal(b.gy.toarray(), J[nx:, nx:n])
    np.testing.assert_array_equal(b.gu.toarray(), J[nx:, n:])


def test_dc1a_ke_computed_gives_zero_regulator_output():
    c, pf = case_pf("two-area")
    eq = initialize(c, pf)
    b, _ = eq.model.block_of("exciter", "G1")
    for g in eq.model.generators:
        assert abs(eq.value(f"{g}.exc.vr")) < 1e-14
    efd = np.array([eq.value(f"{g}.exc.efd") for g in b.labels])
    np.testing.assert_allclose(b.params["ke"], -b.params["aex"] * np.exp(b.params["bex"] * efd))
    # Vref equals the terminal voltage when VR = 0 (no steady-state error)
    for g in c.generators:
        assert abs(eq.value(f"{g.name}.vref") - g.v_set_pu) < 1e-9


def test_state_names_and_partition():
    c, pf = case_pf("two-area")
    m = initialize(c, pf).model
    for nm in ("G2.omega", "G2.delta", "G2.exc.vr", "G2.exc.efd", "G2.gov.pm", "G2.eq_pp"):
        assert nm in m.state_names
    assert "G2.exc.vm" in m.algebraic_names        # TR = 0: the transducer is algebraic
    assert "bus6.vr" in m.algebraic_names
    assert set(m.input_names) >= {"G2.vs", "G2.vref", "G2.pref", "G2.dtm"}
    part = m.state_partition()
    assert sorted(k for v in part.values() for k in v) == list(range(m.nx))
    assert all(m.state_names[k].startswith("G3.") for k in part["G3"])


def test_quadratic_saturation_fits_s10_s12():
    a, b = _quadratic_saturation(0.1, 0.3, "g")
    assert b * (1.0 - a) ** 2 == pytest.approx(0.1)          # ψI(1.0) = 1.0·S(1.0)
    assert b * (1.2 - a) ** 2 == pytest.approx(1.2 * 0.3)    # ψI(1.2) = 1.2·S(1.2)
    with pytest.raises(CaseDataError):
        _quadratic_saturation(0.1, 0.0, "g")


def test_load_below_threshold_is_constant_impedance():
    from pssynth.powersys.models.load import KERNEL, THRESHOLD_BAND_PU, load_params
    ld = Load(name="L", bus=1, p_mw=100.0, q_mvar=50.0, p_z=0.0, p_i=0.0, p_p=1.0,
              q_z=0.0, q_i=0.0, q_p=1.0)
    p = load_params([ld], 100.0, np.array([1.0]))
    d = THRESHOLD_BAND_PU
    for v in (1.05, 0.9, 0.7 + d):      # constant power above the threshold band
        ir, ii = KERNEL.current({"v_re": np.array([v]), "v_im": np.array([0.0])}, p)
        s = v * (ir - 1j * ii)
        assert s[0] == pytest.approx(1.0 + 0.5j)
    for v in (0.7 - d, 0.5, 0.1):       # constant impedance below: S ∝ V², continuous
        ir, ii = KERNEL.current({"v_re": np.array([0.0]), "v_im": np.array([v])}, p)
        s = (1j * v) * np.conj(ir + 1j * ii)
        assert s[0] == pytest.approx((1.0 + 0.5j) * (v / 0.7) ** 2)


def test_load_conversion_is_smooth_and_its_jacobian_exact_in_the_band():
    """The P → Z conversion has a continuous value and slope (no kink at Vth on which
    Newton can stall), and the analytic Jacobian is right inside the band."""
    from pssynth.powersys.models.load import KERNEL, THRESHOLD_BAND_PU, load_params
    ld = Load(name="L", bus=1, p_mw=100.0, q_mvar=50.0, p_z=0.1, p_i=0.3, p_p=0.6,
              q_z=0.0, q_i=0.0, q_p=1.0)
    p = load_params([ld], 100.0, np.array([1.0]))
    d = THRESHOLD_BAND_PU

    def i_mag(v):
        ir, ii = KERNEL.current({"v_re": np.array([v]), "v_im": np.array([0.0])}, p)
        return float(np.hypot(ir, ii)[0])

    e = 1e-7
    for v in (0.7 - d, 0.7, 0.7 + d):             # band edges and the threshold
        left = (i_mag(v) - i_mag(v - e)) / e
        right = (i_mag(v + e) - i_mag(v)) / e
        assert abs(left - right) < 1e-4 * max(1.0, abs(left)), (v, left, right)
        assert abs(i_mag(v + e) - i_mag(v - e)) < 1e-5
    rng = np.random.default_rng(3)
    for v in np.linspace(0.7 - 0.99 * d, 0.7 + 0.99 * d, 7):
        ang = rng.uniform(-np.pi, np.pi)
        vr, vi = v * np.cos(ang), v * np.sin(ang)
        J = KERNEL.jacobian({"v_re": np.array([vr]), "v_im": np.array([vi])}, p)
        for k, var in enumerate(("v_re", "v_im")):
            hi = {"v_re": np.array([vr]), "v_im": np.array([vi])}
            lo = {"v_re": np.array([vr]), "v_im": np.array([vi])}
            hi[var] = hi[var] + 1e-7
            lo[var] = lo[var] - 1e-7
            fd = (np.array(KERNEL.residual(hi, p)) - np.array(KERNEL.residual(lo, p))) / 2e-7
            for j, eq in enumerate(("ir", "ii")):
                assert J[(eq, var)][0] == pytest.approx(fd[j, 0], rel=1e-6, abs=1e-6)


def test_pss_leadlag_conversion_matches_transfer_function():
    k = PssController.lead_lag(tw_s=10.0, k=20.0, t1_s=0.05, t2_s=0.02, t3_s=3.0, t4_s=5.4)
    assert k.order == 2
    s = np.array([0.1j, 1j, 5j, 30j])
    expected = 20.0 * (s * 10 / (1 + s * 10)) * (1 + 0.05 * s) / (1 + 0.02 * s) \
        * (1 + 3.0 * s) / (1 + 5.4 * s)
    np.testing.assert_allclose(k.transfer_function(s), expected, rtol=1e-12)
    assert PssController.from_dict(k.to_dict()) == k
    with pytest.raises(CaseDataError):
        PssController.lead_lag(tw_s=1.0, k=1.0, t1_s=0.1, t2_s=0.0)
    with pytest.raises(CaseDataError):
        PssController(tw_s=0.0)
    with pytest.raises(CaseDataError):
        PssController(tw_s=1.0, A=np.eye(2), B=np.ones((3, 1)), C=np.ones((1, 2)))


def test_bad_pss_mapping_is_rejected():
    c, pf = case_pf("two-area")
    with pytest.raises(CaseDataError, match="G9"):
        initialize(c, pf, pss={"G9": PssController.washout_only(1.0)})
    with pytest.raises(CaseDataError):
        initialize(c, pf, pss={"G1": 5.0})


def test_split_residual_equals_the_kernels_full_residual():
    """The simulator's residual (linear terms in one sparse product + nonlinear remainders)
    is the kernels' residual, for every model, away from the equilibrium, after a trip
    (on = 0 changes the stator rows) and with loads below their threshold voltage."""
    c = _mixed_case()
    eq = initialize(c, solve_power_flow(c))
    m = eq.model
    tripped = m.with_params("machine", "machine.genrou", "G3", on=0.0)
    rng = np.random.default_rng(7)
    for model in (m, tripped):
        for scale in (0.03, 0.3, 1.0):
            w = np.array(eq.w0) + rng.normal(scale=scale, size=len(eq.w0))
            full = model.plan.raw_residual_full(w)
            np.testing.assert_allclose(model.raw_residual(w), full, rtol=1e-12, atol=1e-12)
        # a bolted-fault-like point: all bus voltages near zero (loads below Vth)
        w = np.array(eq.w0)
        w[model.bus_vr] *= 1e-3
        w[model.bus_vi] *= 1e-3
        np.testing.assert_allclose(model.raw_residual(w), model.plan.raw_residual_full(w),
                                   rtol=1e-12, atol=1e-12)


def _split_jacobian(model, w):
    """dF/dw as the simulator refreshes it: constant part + the remainders' partials."""
    pl = model.plan
    return sp.csc_matrix((pl.jacobian_data(w), pl.indices, pl.indptr),
                         shape=(model.n, len(model.names))).toarray()


@pytest.mark.parametrize("name", ["two-area", "kundur", "mixed"])
def test_split_jacobian_equals_the_full_analytic_and_finite_difference_jacobian(name):
    """The simulator's Jacobian (the linear matrix assembled once plus the partials of the
    nonlinear remainders) equals the kernels' full analytic Jacobian to round-off and the
    finite-difference Jacobian of the residual, at random points, after a trip (on = 0),
    with frozen controls and with every bus voltage below the loads' threshold band."""
    c = _mixed_case() if name == "mixed" else case_pf(name)[0]
    eq = initialize(c, solve_power_flow(c))
    m, tripped, frozen = model_variants(eq)
    rng = np.random.default_rng(11)
    low = np.array(eq.w0)
    low[m.bus_vr] *= 0.4           # |V| ≈ 0.4 pu: below Vth − δ = 0.65 pu
    low[m.bus_vi] *= 0.4
    band = np.array(eq.w0)
    band[m.bus_vr] *= 0.7          # inside the smoothing band around 0.7 pu
    band[m.bus_vi] *= 0.7
    points = [np.array(eq.w0) + rng.normal(scale=s, size=len(eq.w0)) for s in (0.03, 0.3)]
    points += [low + rng.normal(scale=0.01, size=len(eq.w0)),
               band + rng.normal(scale=0.003, size=len(eq.w0))]
    for model in (m, tripped, frozen):
        for w in points:
            J = _split_jacobian(model, w)
            full = model.jacobian(w).toarray()
            np.testing.assert_allclose(J, full, rtol=1e-12, atol=1e-12)
            Jfd = _fd_jacobian(model, w)
            rel = np.abs(J - Jfd) / np.maximum(1.0, np.abs(Jfd))
            k = np.unravel_index(np.argmax(rel), rel.shape)
            assert rel.max() < 1e-6, (model.names[k[0]], model.names[k[1]], J[k], Jfd[k])


def test_a_wrong_nonlinear_jacobian_is_caught_when_the_model_is_built(monkeypatch):
    from pssynth.powersys.models import machine

    c, pf = case_pf("two-area")
    jac = machine.FifthOrder.jacobian_nonlinear

    def wrong(self, v, q):
        out = jac(self, v, q)
        out[("omega", "id")] = 1.01 * out[("omega", "id")]
        return out

    monkeypatch.setattr(machine.FifthOrder, "jacobian_nonlinear", wrong)
    with pytest.raises(AssertionError, match="Jacobian split"):
        initialize(c, pf)


def test_a_wrong_linear_split_is_caught_when_the_model_is_built(monkeypatch):
    from pssynth.powersys.models import governor

    c, pf = case_pf("two-area")
    lin = governor.Thermal.linear
    monkeypatch.setattr(governor.Thermal, "linear",
                        lambda self, p, probe: {k: 1.1 * v for k, v in lin(self, p, probe).items()})
    with pytest.raises(AssertionError, match="residual split"):
        initialize(c, pf)
