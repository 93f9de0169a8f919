"""Algorithms II + III (algorithms/algorithm2_3_dynamic.py), checked independently of the
LMI solver."""

from __future__ import annotations

import time

import control
import numpy as np
import pytest

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms._decentral import compress_rows
from pssynth.synthesis.algorithms.algorithm1_static import closed_loop_lmi
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (
    DynamicOFResult, dynamic_output_feedback, extended_subsystem, full_closed_loop,
    line_search_trace)
from pssynth.synthesis.plant import InterconnectedPlant
from pssynth.synthesis.results import SynthesisResult
from pssynth.synthesis.testing import random_stabilisable_plant


# --------------------------------------------------------------------------- helpers

def closed_loop_poles_control(plant, ctrl):
    """Full-plant closed-loop poles by python-control (u = K(s) y, positive feedback)."""
    P = control.ss(plant.A, plant.B, plant.C, np.zeros((plant.q, plant.m)))
    K = ctrl.to_statespace()
    cl = control.feedback(P, K, sign=+1)
    return np.linalg.eigvals(np.asarray(cl.A))


def independent_check(plant, r):
    """Every claimed success is re-derived here; returns the spectral abscissa."""
    assert r.success and r.certified and r.controller is not None
    ctrl = r.controller
    # local controllers of the requested orders, decentralized (one per subsystem)
    assert tuple(k.order for k in ctrl.local) == r.orders
    for k, su, sy in zip(ctrl.local, plant.input_slices, plant.output_slices):
        assert k.n_outputs == su.stop - su.start and k.n_inputs == sy.stop - sy.start
    poles = closed_loop_poles_control(plant, ctrl)
    assert len(poles) == plant.n + sum(r.orders)
    sa = float(np.max(poles.real))
    assert sa < 0
    # the BMI (5.35) at the returned point, rebuilt from the controllers
    Acl, Q = [], []
    Hc = [compress_rows(np.asarray(h)) for h in plant.H_list()]
    pads = []
    for i, k in enumerate(ctrl.local):
        At, Bt, Ct = extended_subsystem(*plant.block(i), k.order)
        K = np.block([[k.A, k.B], [k.C, k.D]])
        Acl.append(At + Bt @ K @ Ct)
        pads.append(k.order)
    ne = [a.shape[0] for a in Acl]
    Aclb = np.zeros((sum(ne), sum(ne)))
    Qb = np.zeros_like(Aclb)
    off = 0
    for a, q_ in zip(Acl, r.variables["Q_i"]):
        Aclb[off:off + len(a), off:off + len(a)] = a
        Qb[off:off + len(a), off:off + len(a)] = q_
        off += len(a)
    Hext = []
    for h in Hc:
        He = np.zeros((h.shape[0], sum(ne)))
        off = 0
        for i, s in enumerate(plant.state_slices):
            He[:, off:off + s.stop - s.start] = h[:, s]
            off += ne[i]
        Hext.append(He)
    xi = np.array(r.xi)
    gam = [1.0 / x ** 2 if np.isfinite(x) else 1.0 for x in xi]
    L = closed_loop_lmi(Aclb, Qb, Hext, gam)
    assert np.max(np.linalg.eigvalsh(0.5 * (L + L.T))) < 0
    assert np.min(np.linalg.eigvalsh(Qb)) > 0
    # reported unstable local controllers are exactly those with Re(eig A_ci) >= 0
    unst = tuple(i for i, k in enumerate(ctrl.local)
                 if k.order and np.max(np.linalg.eigvals(k.A).real) >= 0)
    assert r.unstable_controllers == unst
    if np.all(xi >= 1.0):
        assert r.nominal_certified_by == "lyapunov"
    else:
        assert r.nominal_certified_by == "eigenvalues"
    return sa


def assert_trace_monotone(r):
    tr = [e["trace_XY"] for e in r.iterations if e.get("trace_XY") is not None]
    for a, b in zip(tr, tr[1:]):
        assert b <= a + 1e-9 * max(1.0, abs(a))
    ntil = r.settings["orders"] and None
    return tr


def run_instances(seeds, sizes_fn, orders_fn, *, coupling=0.8, time_scales=5.0, **kw):
    stats = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        sizes = sizes_fn(rng)
        orders = orders_fn(rng, sizes)
        known = random_stabilisable_plant(rng, sizes, orders=orders, coupling=coupling,
                                          time_scales=time_scales)
        # the witness really stabilises the full plant
        assert np.max(np.linalg.eigvals(full_closed_loop(known.plant,
                                                         known.controller)).real) < 0
        t0 = time.perf_counter()
        r = dynamic_output_feedback(known.plant, orders, raise_on_failure=False, **kw)
        dt = time.perf_counter() - t0
        assert_trace_monotone(r)
        if r.success:
            independent_check(known.plant, r)
        else:
            assert r.message.startswith("failed (") and r.stop_reason
            assert r.controller is None
        stats.append({"seed": seed, "sizes": sizes, "orders": orders,
                      "success": r.success, "iterations": len(r.iterations) - 1,
                      "time_s": dt, "stop": r.stop_reason, "message": r.message,
                      "xi_min": min(r.xi) if r.xi else None,
                      "open_loop_unstable": known.open_loop_unstable})
    return stats


def print_stats(stats, title):
    ok = [s for s in stats if s["success"]]
    its = [s["iterations"] for s in stats]
    print(f"\n{title}: success {len(ok)}/{len(stats)}; iterations min/median/max "
          f"{min(its)}/{int(np.median(its))}/{max(its)}; time median "
          f"{np.median([s['time_s'] for s in stats]):.2f} s")
    for s in stats:
        print(f"  seed {s['seed']:3d} sizes {s['sizes']} orders {s['orders']} "
              f"{'OK  ' if s['success'] else 'FAIL'} it={s['iterations']:2d} "
              f"t={s['time_s']:.1f}s xi_min={s['xi_min'] if s['xi_min'] is None else round(s['xi_min'], 3)} "
              f"| {s['stop'][:70]}" + ("" if s["success"] else f" | {s['message'][:160]}"))


def small_sizes(rng):
    N = int(rng.integers(2, 4))
    return [(int(n), 1, 1) for n in rng.integers(2, 5, N)]


def mixed_orders(rng, sizes):
    return [int(rng.integers(0, 3)) for _ in sizes]


# --------------------------------------------------------------------------- units

def test_extended_subsystem_closed_loop_formula():
    rng = np.random.default_rng(0)
    A, B, C = rng.standard_normal((3, 3)), rng.standard_normal((3, 2)), \
        rng.standard_normal((1, 3))
    Ac, Bc, Cc, Dc = (rng.standard_normal(s) for s in ((2, 2), (2, 1), (2, 2), (2, 1)))
    At, Bt, Ct = extended_subsystem(A, B, C, 2)
    K = np.block([[Ac, Bc], [Cc, Dc]])
    expect = np.block([[A + B @ Dc @ C, B @ Cc], [Bc @ C, Ac]])
    assert np.allclose(At + Bt @ K @ Ct, expect)


def test_line_search_is_exact_minimiser_on_unit_interval():
    rng = np.random.default_rng(1)
    for _ in range(20):
        blocks = [int(rng.integers(1, 4)) for _ in range(3)]
        mk = lambda: [(lambda M: M + M.T)(rng.standard_normal((b, b))) for b in blocks]
        Xk, Yk, dX, dY = mk(), mk(), mk(), mk()
        t, f = line_search_trace(Xk, Yk, dX, dY)
        grid = np.linspace(0, 1, 2001)
        vals = [sum(np.trace((y + s * dy) @ (x + s * dx))
                    for x, y, dx, dy in zip(Xk, Yk, dX, dY)) for s in grid]
        assert 0.0 <= t <= 1.0
        assert f <= min(vals) + 1e-9
        assert f == pytest.approx(sum(np.trace((y + t * dy) @ (x + t * dx))
                                      for x, y, dx, dy in zip(Xk, Yk, dX, dY)))


# --------------------------------------------------------------------------- algorithm

def test_scalar_unstable_example_with_mixed_orders():
    p = InterconnectedPlant(A=[[1.0, 0.2], [0.1, 0.5]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)))
    r = dynamic_output_feedback(p, orders=[1, 0])
    independent_check(p, r)
    assert r.orders == (1, 0)
    tfs = r.transfer_functions()
    assert len(tfs) == 2 and all(isinstance(t, control.TransferFunction) for t in tfs)
    assert r.local_controllers[1].order == 0


def test_fast_random_subset_certified_and_monotone():
    """A small fixed subset of the 30-instance study (the slow test has all)."""
    stats = run_instances(range(4), small_sizes, mixed_orders)
    print_stats(stats, "Algorithms II-III, fast subset")
    assert sum(s["success"] for s in stats) >= 3


def test_xi_min_one_gives_lyapunov_certificate():
    rng = np.random.default_rng(7)
    sizes, orders = [(3, 1, 1), (2, 1, 1), (3, 1, 1)], [1, 0, 2]
    known = random_stabilisable_plant(rng, sizes, orders=orders, coupling=0.5)
    r = dynamic_output_feedback(known.plant, orders, xi_min=1.0)
    independent_check(known.plant, r)
    assert r.nominal_certified_by == "lyapunov"
    assert min(r.xi) >= 1.0 - 1e-9


def test_alpha_degree_of_stability():
    rng = np.random.default_rng(3)
    sizes, orders = [(2, 1, 1), (3, 1, 1)], [1, 1]
    known = random_stabilisable_plant(rng, sizes, orders=orders, coupling=0.3, decay=2.0)
    r = dynamic_output_feedback(known.plant, orders, alpha=0.2, xi_min=1.0)
    sa = independent_check(known.plant, r)
    assert sa < -0.2 * (1 - 1e-6)


def test_progress_log_and_limits():
    rng = np.random.default_rng(5)
    sizes, orders = [(4, 1, 1), (3, 1, 1), (4, 1, 1)], [2, 1, 1]
    known = random_stabilisable_plant(rng, sizes, orders=orders, coupling=0.9,
                                      time_scales=20.0)
    seen = []
    r = dynamic_output_feedback(known.plant, orders, progress=seen.append, max_iter=3,
                                raise_on_failure=False)
    assert len(seen) == len(r.iterations) >= 1
    for e in seen:     # Table 5.3 columns
        assert {"iteration", "inner_iterations", "trace_XY", "objective", "time_s"} <= set(e)
    assert [e["iteration"] for e in seen] == list(range(len(seen)))
    assert len(r.iterations) - 1 <= 3
    assert r.stop_reason
    r0 = dynamic_output_feedback(known.plant, orders, time_limit_s=0.0,
                                 raise_on_failure=False)
    assert len(r0.iterations) == 1
    assert "time limit" in r0.stop_reason or "converged" in r0.stop_reason \
        or "controller found" in r0.stop_reason


def test_infeasible_robustness_demand_raises_with_binding():
    rng = np.random.default_rng(2)
    known = random_stabilisable_plant(rng, [(2, 1, 1), (2, 1, 1)], orders=[1, 1],
                                      coupling=0.9)
    with pytest.raises(InfeasibleError) as ei:
        dynamic_output_feedback(known.plant, [1, 1], xi_min=1e4)
    assert ei.value.binding == "lmi_B_C"
    assert "xi_min" in str(ei.value)


def test_bad_orders_rejected():
    p = InterconnectedPlant(A=[[1.0, 0.2], [0.1, 0.5]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)))
    for bad in ([1], [1, -1], [0.5, 1]):
        with pytest.raises(SynthesisInputError):
            dynamic_output_feedback(p, bad)


def test_result_frozen_and_json_round_trip(tmp_path):
    p = InterconnectedPlant(A=[[1.0, 0.2], [0.1, 0.5]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)))
    r = dynamic_output_feedback(p, orders=[1, 1])
    with pytest.raises(Exception):
        r.stop_reason = "x"
    path = tmp_path / "dyn.json"
    r.save(path)
    r2 = SynthesisResult.load(path)
    assert isinstance(r2, DynamicOFResult) and r2.success
    assert r2.orders == r.orders and r2.xi == r.xi
    for a, b in zip(r2.local_controllers, r.local_controllers):
        assert np.array_equal(a.A, b.A) and np.array_equal(a.D, b.D)
    # stored transfer-function coefficients reproduce the state-space frequency response
    for k, tfc in zip(r2.local_controllers, r2.tf_coefficients):
        ch = tfc["channels"][0]
        assert len(ch["den"]) <= k.order + 1
        s0 = 0.7j
        g_ss = (k.C @ np.linalg.solve(s0 * np.eye(k.order) - k.A, k.B) + k.D)[0, 0]
        assert np.polyval(ch["num"], s0) / np.polyval(ch["den"], s0) == \
            pytest.approx(g_ss, rel=1e-6, abs=1e-9)


# --------------------------------------------------------------------------- study

def study_sizes(rng):
    N = int(rng.integers(2, 5))
    return [(int(n), 1, 1) for n in rng.integers(2, 7, N)]


@pytest.mark.slow
def test_success_rate_30_instances():
    stats = run_instances(range(100, 130), study_sizes, mixed_orders)
    print_stats(stats, "Algorithms II-III, 30 random instances (time_scales 5, coupling 0.8)")
    rate = sum(s["success"] for s in stats) / len(stats)
    assert rate >= 0.7


@pytest.mark.slow
def test_success_rate_30_hard_instances():
    """Badly scaled (factors up to 20) and strongly coupled: CCL iterations needed."""
    stats = run_instances(range(200, 230), study_sizes, mixed_orders, coupling=0.9,
                          time_scales=20.0)
    print_stats(stats, "Algorithms II-III, 30 hard instances (time_scales 20, coupling 0.9)")
    rate = sum(s["success"] for s in stats) / len(stats)
    assert rate >= 0.5


@pytest.mark.slow
def test_success_rate_30_instances_xi_min_one():
    """Unscaled plants whose witness satisfies the BMI with xi_i >= 1: insist on it."""
    stats = run_instances(range(300, 330), study_sizes, mixed_orders, coupling=0.8,
                          time_scales=1.0, xi_min=1.0)
    print_stats(stats, "Algorithms II-III, 30 instances with xi_min = 1")
    rate = sum(s["success"] for s in stats) / len(stats)
    assert rate >= 0.5


def test_max_margin_k_step_certified_and_within_bound():
    """Algorithm III's well-centred stage: it runs (the log message says so), the K_D
    returned is certified independently and respects ||K_i|| <= k_bound; bad k_step /
    k_bound values are rejected."""
    p = InterconnectedPlant(A=[[1.0, 0.2], [0.1, 0.5]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)))
    rn = dynamic_output_feedback(p, orders=[1, 0])
    import pssynth.synthesis.algorithms.algorithm2_3_dynamic as dof
    msgs = []
    orig = dof._kstep_solve

    def spy(*a, **k):
        out = orig(*a, **k)
        msgs.append(out[4])
        return out

    dof._kstep_solve = spy
    try:
        rm = dynamic_output_feedback(p, orders=[1, 0], k_step="max_margin", k_bound=60.0)
    finally:
        dof._kstep_solve = orig
    assert msgs and msgs[-1].startswith("max-margin K_D")
    for r in (rn, rm):
        independent_check(p, r)
    for k in rm.controller.local:     # scaling=None: the LMI's K is the controller's
        K = np.block([[k.A, k.B], [k.C, k.D]]) if k.order else np.asarray(k.D)
        assert np.linalg.norm(K, 2) <= 60.0 * (1 + 1e-5)
    assert rm.settings["k_step"] == "max_margin"
    with pytest.raises(SynthesisInputError, match="k_step"):
        dynamic_output_feedback(p, orders=[1, 0], k_step="centre")
    with pytest.raises(SynthesisInputError, match="k_bound"):
        dynamic_output_feedback(p, orders=[1, 0], k_step="max_margin", k_bound=0.0)


def test_options_object_and_keywords_give_the_same_design():
    from pssynth.errors import OptionError
    from pssynth.synthesis.algorithms.algorithm2_3_dynamic import DynamicOptions

    p = InterconnectedPlant(A=[[1.0, 0.2], [0.1, 0.5]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)))
    a = dynamic_output_feedback(p, [1, 0], DynamicOptions(k_step="max_margin", k_bound=60.0))
    b = dynamic_output_feedback(p, [1, 0], k_step="max_margin", k_bound=60.0)
    assert a.settings == b.settings and a.settings["k_bound"] == 60.0
    for ka, kb in zip(a.variables["K_i"], b.variables["K_i"]):
        assert np.array_equal(ka, kb)
    # a keyword replaces the value of the options object
    c = dynamic_output_feedback(p, [1, 0], DynamicOptions(k_bound=60.0), k_bound=50.0,
                                k_step="max_margin")
    assert c.settings["k_bound"] == 50.0
    with pytest.raises(OptionError, match="kstep"):
        dynamic_output_feedback(p, [1, 0], kstep="max_margin")


@pytest.mark.parametrize("k_step", ["least_norm", "max_margin"])
def test_certificate_lists_the_named_lmis(k_step):
    """Every LMI handed to the solver is a named LMI, re-evaluated in the certificate
    (issue 22): the strict ones hold with the certificate's margin, the non-strict
    coupling (5.47) and gain norms to the solver's tolerance."""
    from pssynth.synthesis.testing import two_unstable_stations
    r = dynamic_output_feedback(two_unstable_stations(), orders=[1, 0], k_step=k_step)
    eigs = r.certificate.lmi_min_eigs
    strict = ["LMI-B in Y (5.45)", "LMI-C in X (5.40)", "BMI (5.35) in K_D at Q = Y*"]
    strict += [f"station {i} Lyapunov Y_{i} > 0 (5.45)" for i in range(2)]
    if k_step == "max_margin":
        strict.append("BMI (5.35) + s I in K_D at Q = Y* (max-margin stage)")
    loose = [f"station {i} coupling [[Y_{i}, I], [I, X_{i}]] >= 0 (5.47)" for i in range(2)]
    loose += [f"station {i} gain norm [[tau I, K_{i}], [K_{i}', I]] >= 0 (Alg. III)"
              for i in range(2)]
    for name in strict:
        assert name in eigs and eigs[name] >= r.certificate.margin, (name, sorted(eigs))
    for name in loose:
        assert name in eigs and eigs[name] >= -1e-7, (name, eigs.get(name))
    # the solver's point of (5.35) is the numpy certificate's (the same K_D and Q)
    assert eigs["BMI (5.35) in K_D at Q = Y*"] == pytest.approx(
        eigs["bmi_5_35 (-max eig)"], rel=1e-6, abs=1e-9)
