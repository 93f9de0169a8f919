"""Test helper: a pssynth case as a MATPOWER-style ppc, solved by pandapower.

pandapower's own ``from_ppc`` converter builds the network (lines, tap and phase-shift
transformers), so the check is independent of pssynth's admittance assembly.
"""

from __future__ import annotations

import numpy as np

from pssynth.powersys.case import Case


def case_to_ppc(case: Case) -> dict:
    """The case in MATPOWER case format version 2 (loads and shunts lumped per bus)."""
    idx = case.bus_index
    S = case.base_mva
    slack_bus = case.slack_generator.bus
    pv = {g.bus for g in case.generators if g.in_service}
    bus = np.zeros((len(case.buses), 13))
    for k, b in enumerate(case.buses):
        typ = 3 if b.number == slack_bus else 2 if b.number in pv else 1
        bus[k] = [b.number, typ, 0, 0, 0, 0, 1, b.v_pu, b.va_deg, b.base_kv, 1, 1.5, 0.5]
    for ld in case.loads:
        if ld.in_service:
            bus[idx[ld.bus], 2] += ld.p_mw
            bus[idx[ld.bus], 3] += ld.q_mvar
    for sh in case.shunts:
        if sh.in_service:
            bus[idx[sh.bus], 4] += sh.g_mw
            bus[idx[sh.bus], 5] += sh.b_mvar
    gens = []
    for g in case.generators:
        if g.in_service:
            gens.append([g.bus, g.p_mw, 0, 9999, -9999, g.v_set_pu, g.mva_base, 1, 9999, -9999])
    branch = []
    for ln in case.lines:
        z, b = ln.series_shunt_pu(S, case.bus(ln.from_bus).base_kv, case.f_hz)
        branch.append([ln.from_bus, ln.to_bus, z.real, z.imag, b, 0, 0, 0, 0, 0,
                       int(ln.in_service), -360, 360])
    for tr in case.transformers:
        z = tr.series_pu(S)
        f, t, a, shift = tr.from_bus, tr.to_bus, tr.tap_ratio, tr.shift_deg
        if case.bus(f).base_kv < case.bus(t).base_kv:
            # pandapower's converter models taps on the HV side; a tap a at the LV (from)
            # end with z is the same two-port as a tap 1/a at the HV end with z·a².
            f, t, z, a, shift = t, f, z * a * a, 1.0 / a, -shift
        branch.append([f, t, z.real, z.imag, 0, 0, 0, 0, a, shift, int(tr.in_service),
                       -360, 360])
    return {"version": "2", "baseMVA": S, "bus": bus, "gen": np.array(gens, dtype=float),
            "branch": np.array(branch, dtype=float)}


def solve_with_pandapower(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """(|V| pu, angle deg) in the case's bus order, from pandapower's Newton solver."""
    import warnings

    import pandapower as pp
    from pandapower.converter.pypower.from_ppc import from_ppc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        net = from_ppc(case_to_ppc(case), f_hz=case.f_hz, validate_conversion=False)
        pp.runpp(net, algorithm="nr", tolerance_mva=1e-10, max_iteration=50,
                 calculate_voltage_angles=True, trafo_model="pi", init="dc")
    order = [int(i) for i in net.bus.name] if net.bus.name.notna().all() else None
    vm, va = net.res_bus.vm_pu.to_numpy(), net.res_bus.va_degree.to_numpy()
    if order is not None and sorted(order) == sorted(b.number for b in case.buses):
        pos = {n: k for k, n in enumerate(order)}
        sel = [pos[b.number] for b in case.buses]
        vm, va = vm[sel], va[sel]
    return vm, va
