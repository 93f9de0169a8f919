"""Test helper: pssynth cases to and from pandapower networks (the independent solver)."""

from __future__ import annotations

import math

import numpy as np

from pssynth.powersys.case import Bus, Case, Device, Generator, Line, Load, Shunt


def to_pandapower(case: Case):
    """A pandapower network equivalent to ``case`` (loads constant power)."""
    import pandapower as pp

    net = pp.create_empty_network(sn_mva=case.base_mva, f_hz=case.f_hz)
    pidx = {}
    for b in case.buses:
        pidx[b.number] = pp.create_bus(net, vn_kv=b.base_kv, name=b.name)
    for ln in case.lines:
        kv = case.bus(ln.from_bus).base_kv
        z, bsh = ln.series_shunt_pu(case.base_mva, kv, case.f_hz)
        zb = kv ** 2 / case.base_mva
        c_nf = bsh / (2 * math.pi * case.f_hz * zb) * 1e9
        pp.create_line_from_parameters(net, pidx[ln.from_bus], pidx[ln.to_bus], length_km=1.0,
                                       r_ohm_per_km=z.real * zb, x_ohm_per_km=z.imag * zb,
                                       c_nf_per_km=c_nf, max_i_ka=100.0, name=ln.name,
                                       in_service=ln.in_service)
    for tr in case.transformers:
        hv, lv = tr.from_bus, tr.to_bus
        if case.bus(hv).base_kv < case.bus(lv).base_kv:
            hv, lv = lv, hv
        assert tr.tap_ratio == 1.0 and tr.shift_deg == 0.0, "helper handles nominal taps only"
        vk = abs(complex(tr.r_pu, tr.x_pu)) * 100
        pp.create_transformer_from_parameters(
            net, pidx[hv], pidx[lv], sn_mva=tr.mva_base, vn_hv_kv=case.bus(hv).base_kv,
            vn_lv_kv=case.bus(lv).base_kv, vk_percent=vk, vkr_percent=tr.r_pu * 100,
            pfe_kw=0.0, i0_percent=0.0, name=tr.name, in_service=tr.in_service)
    for g in case.generators:
        if not g.in_service:
            continue
        if g.slack:
            pp.create_ext_grid(net, pidx[g.bus], vm_pu=g.v_set_pu,
                               va_degree=case.bus(g.bus).va_deg)
        else:
            pp.create_gen(net, pidx[g.bus], p_mw=g.p_mw, vm_pu=g.v_set_pu, name=g.name)
    for ld in case.loads:
        if ld.in_service:
            pp.create_load(net, pidx[ld.bus], p_mw=ld.p_mw, q_mvar=ld.q_mvar, name=ld.name)
    for sh in case.shunts:
        if sh.in_service:
            pp.create_shunt(net, pidx[sh.bus], q_mvar=-sh.b_mvar, p_mw=sh.g_mw, name=sh.name)
    return net, pidx


def from_pandapower(net, name: str) -> Case:
    """A pssynth case from a pandapower network with lines, gens, ext_grid, loads only."""
    classical = {"h_s": 5.0, "xd_p": 0.3}
    buses = tuple(Bus(number=int(i) + 1, name=f"B{int(i) + 1}", base_kv=float(r.vn_kv))
                  for i, r in net.bus.iterrows())
    lines = []
    for i, r in net.line.iterrows():
        lines.append(Line(name=f"L{i}", from_bus=int(r.from_bus) + 1, to_bus=int(r.to_bus) + 1,
                          length_km=float(r.length_km) / int(r.parallel),
                          r_ohm_per_km=float(r.r_ohm_per_km), x_ohm_per_km=float(r.x_ohm_per_km),
                          c_uf_per_km=float(r.c_nf_per_km) * 1e-3 * int(r.parallel) ** 2))
    gens = []

    def dev(fam, model, p):
        return Device(fam, model, p)

    for i, r in net.ext_grid.iterrows():
        gens.append(Generator(name=f"S{i}", bus=int(r.bus) + 1, mva_base=100.0, p_mw=0.0,
                              v_set_pu=float(r.vm_pu), slack=True,
                              machine=dev("machine", "classical", classical),
                              exciter=dev("exciter", "none", {}),
                              governor=dev("governor", "none", {}), pss=dev("pss", "none", {})))
    for i, r in net.gen.iterrows():
        gens.append(Generator(name=f"G{i}", bus=int(r.bus) + 1, mva_base=100.0,
                              p_mw=float(r.p_mw), v_set_pu=float(r.vm_pu),
                              machine=dev("machine", "classical", classical),
                              exciter=dev("exciter", "none", {}),
                              governor=dev("governor", "none", {}), pss=dev("pss", "none", {})))
    loads = tuple(Load(name=f"D{i}", bus=int(r.bus) + 1, p_mw=float(r.p_mw),
                       q_mvar=float(r.q_mvar)) for i, r in net.load.iterrows())
    shunts = tuple(Shunt(name=f"SH{i}", bus=int(r.bus) + 1, g_mw=float(r.p_mw),
                         b_mvar=-float(r.q_mvar)) for i, r in net.shunt.iterrows())
    return Case(name=name, base_mva=float(net.sn_mva), f_hz=float(net.f_hz), buses=buses,
                lines=tuple(lines), generators=tuple(gens), loads=loads, shunts=shunts)


def solve_pandapower(net) -> tuple[np.ndarray, np.ndarray]:
    """(|V| pu, angle deg) per pandapower bus, after a tight Newton power flow."""
    import pandapower as pp

    pp.runpp(net, algorithm="nr", tolerance_mva=1e-10, max_iteration=50, init="dc",
             calculate_voltage_angles=True, trafo_model="pi")
    return net.res_bus.vm_pu.to_numpy(), net.res_bus.va_degree.to_numpy()
