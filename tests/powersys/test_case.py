"""Case data model and case files: round trip, validation, malformed input."""

from __future__ import annotations

import copy
import json
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth import cases
from pssynth.errors import CaseDataError
from pssynth.powersys.casefile import (case_from_dict, case_to_dict, dumps_case, load_case,
                                       save_case)


@pytest.fixture(scope="module")
def base_dict():
    return case_to_dict(cases.load("two-area"))


@pytest.mark.parametrize("name", ["two-area", "kundur", "kundur-manual"])
@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_round_trip_is_exact(tmp_path, name, suffix):
    case = cases.load(name)
    path = save_case(case, tmp_path / f"c{suffix}")
    again = load_case(path)
    assert again == case
    assert dumps_case(again) == dumps_case(case)


def test_case_is_frozen_and_validated():
    case = cases.load("two-area")
    with pytest.raises(Exception):
        case.name = "x"
    with pytest.raises(TypeError):
        case.generators[0].machine.params["h_s"] = 1.0


def test_two_area_data_as_specified():
    c = cases.load("two-area")
    g = c.generator("G2")
    assert g.mva_base == 1235.0 and c.f_hz == 50.0 and c.base_mva == 100.0
    m = g.machine.values
    assert (m["xd"], m["xd_p"], m["xd_pp"], m["h_s"]) == (2.49, 0.36, 0.24, 3.5)
    from pssynth.powersys.schema import machine_open_circuit_constants
    oc = machine_open_circuit_constants(m)
    assert oc["td0_p_s"] == pytest.approx(6.43, abs=0.01)
    assert oc["td0_pp_s"] == pytest.approx(0.165, abs=1e-3)
    assert oc["tq0_pp_s"] == pytest.approx(2.075, abs=1e-3)
    e = g.exciter.values
    assert (e["ka"], e["ta_s"], e["aex"], e["bex"]) == (187.0, 0.89, 0.014, 1.55)
    assert g.governor.values["r_pu"] == 0.167
    # 110 km single circuit: x = 0.266 ohm/km * 110 / (380^2/100)
    ln = next(x for x in c.lines if x.name == "L7-8a")
    z, b = ln.series_shunt_pu(c.base_mva, 380.0, c.f_hz)
    assert z.imag == pytest.approx(0.266 * 110 / 1444.0)
    assert b == pytest.approx(2 * 3.141592653589793 * 50 * 0.0136e-6 * 110 * 1444.0)


def test_load_share_keeps_the_total():
    c = cases.load("two-area")
    for s in cases.LOAD_SHARES:
        v = cases.with_load_share(c, s)
        assert sum(ld.p_mw for ld in v.loads) == pytest.approx(4000.0)
        assert sum(ld.q_mvar for ld in v.loads) == pytest.approx(270.0)
        assert v.loads[0].p_mw == pytest.approx(4000.0 * s)
    with pytest.raises(CaseDataError, match="share"):
        cases.with_load_share(c, 1.5)


def test_branch_out_helpers():
    c = cases.load("two-area")
    t = cases.with_tie_circuit_out(c)
    out = {ln.name for ln in t.lines if not ln.in_service}
    assert out == {"L7-8b", "L8-9b"}
    with pytest.raises(CaseDataError, match="L99"):
        cases.with_branch_out(c, "L99")
    with pytest.raises(CaseDataError, match="not connected"):
        cases.with_branch_out(c, "L7-8a", "L7-8b")


def _set(path, value):
    def mutate(d):
        obj = d
        for key in path[:-1]:
            obj = obj[key]
        obj[path[-1]] = value
    return mutate


def _delete(path):
    def mutate(d):
        obj = d
        for key in path[:-1]:
            obj = obj[key]
        del obj[path[-1]]
    return mutate


def _append(table, record):
    def mutate(d):
        d[table].append(record)
    return mutate


G = ["generator", 1]
MALFORMED = [
    # (id, mutation, text that the message must contain)
    ("missing name", _delete(["name"]), "name"),
    ("missing base_mva", _delete(["base_mva"]), "base_mva"),
    ("zero base_mva", _set(["base_mva"], 0.0), "base_mva"),
    ("negative f_hz", _set(["f_hz"], -50.0), "f_hz"),
    ("string base", _set(["base_mva"], "100"), "base_mva"),
    ("wrong format", _set(["format"], "matpower"), "format"),
    ("future version", _set(["version"], 99), "version"),
    ("unknown top-level", _set(["buses"], []), "buses"),
    ("bus missing base_kv", _delete(["bus", 3, "base_kv"]), "base_kv"),
    ("bus negative kv", _set(["bus", 3, "base_kv"], -1.0), "base_kv"),
    ("bus number text", _set(["bus", 3, "number"], "4"), "number"),
    ("duplicate bus number", _set(["bus", 3, "number"], 3), "duplicate"),
    ("duplicate bus name", _set(["bus", 3, "name"], "B3"), "duplicate"),
    ("line unknown bus", _set(["line", 0, "to_bus"], 42), "42"),
    ("line zero x", _set(["line", 0, "x_ohm_per_km"], 0.0), "x_ohm_per_km"),
    ("line negative length", _set(["line", 0, "length_km"], -25.0), "length_km"),
    ("line unknown unit", _set(["line", 0, "x_ohm_per_mile"], 0.4), "x_ohm_per_mile"),
    ("line mixed units", _set(["line", 0, "x_pu"], 0.01), "exactly one"),
    ("line self loop", _set(["line", 0, "to_bus"], 5), "different"),
    ("line nan", _set(["line", 0, "r_ohm_per_km"], float("nan")), "r_ohm_per_km"),
    ("duplicate branch name", _set(["line", 1, "name"], "L5-6"), "duplicate"),
    ("transformer zero base", _set(["transformer", 0, "mva_base"], 0.0), "mva_base"),
    ("transformer negative x", _set(["transformer", 0, "x_pu"], -0.1), "x_pu"),
    ("transformer zero tap", _set(["transformer", 0, "tap_ratio"], 0.0), "tap_ratio"),
    ("generator unknown bus", _set(G + ["bus"], 77), "77"),
    ("duplicate generator", _set(G + ["name"], "G1"), "duplicate"),
    ("generator zero mva", _set(G + ["mva_base"], 0.0), "mva_base"),
    ("no slack", _set(["generator", 0, "slack"], False), "slack"),
    ("two slacks", _set(G + ["slack"], True), "slack"),
    ("slack not bool", _set(["generator", 0, "slack"], "yes"), "slack"),
    ("missing machine", _delete(G + ["machine"]), "machine"),
    ("unknown machine model", _set(G + ["machine", "model"], "seventh_order"), "seventh_order"),
    ("machine missing h", _delete(G + ["machine", "h_s"]), "h_s"),
    ("machine zero h", _set(G + ["machine", "h_s"], 0.0), "h_s"),
    ("machine unknown unit", _set(G + ["machine", "h_ms"], 3500.0), "h_ms"),
    ("machine xd below xd_p", _set(G + ["machine", "xd"], 0.3), "xd"),
    ("machine no time constants", _set(G + ["machine", "td_p_s"], 0.0), "td0_p_s"),
    ("exciter unknown model", _set(G + ["exciter", "model"], "dc9z"), "dc9z"),
    ("exciter missing ka", _delete(G + ["exciter", "ka"]), "ka"),
    ("exciter limits crossed", _set(G + ["exciter", "vr_min_pu"], 2.0), "vr_max_pu"),
    ("exciter text gain", _set(G + ["exciter", "ka"], "high"), "ka"),
    ("governor negative droop", _set(G + ["governor", "r_pu"], -0.05), "r_pu"),
    ("q limits crossed", lambda d: (_set(G + ["q_min_mvar"], 500.0)(d),
                                    _set(G + ["q_max_mvar"], 100.0)(d)), "q_min_mvar"),
    ("pss unknown model", _set(G + ["pss", "model"], "magic"), "magic"),
    ("load unknown bus", _set(["load", 0, "bus"], 12), "12"),
    ("load shares", _set(["load", 0, "p_z"], 0.5), "sum to 1"),
    ("load p text", _set(["load", 0, "p_mw"], "1600 MW"), "p_mw"),
    ("isolated bus", _append("bus", {"number": 12, "name": "B12", "base_kv": 380.0}),
     "not connected"),
    ("study unknown fault bus", _set(["study", "fault_bus"], 99), "fault_bus"),
    ("study unknown load", _set(["study", "sweep_loads"], ["L7", "L8"]), "L8"),
    ("bus table not a list", _set(["bus"], {"number": 1}), "bus"),
    ("generator record not a table", _set(["generator", 0], 3), "generator"),
]


@pytest.mark.parametrize("label,mutate,needle", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_cases_raise_typed_errors_naming_the_field(base_dict, label, mutate, needle):
    d = copy.deepcopy(base_dict)
    mutate(d)
    with pytest.raises(CaseDataError) as info:
        case_from_dict(d, source="bad.toml")
    assert needle in str(info.value)
    assert "bad.toml" in str(info.value)


def test_at_least_30_malformed_variants():
    assert len(MALFORMED) >= 30


def test_unreadable_and_syntax_errors(tmp_path):
    with pytest.raises(CaseDataError, match="cannot read"):
        load_case(tmp_path / "missing.toml")
    p = tmp_path / "broken.toml"
    p.write_text("name = \n[[bus]")
    with pytest.raises(CaseDataError, match="invalid TOML"):
        load_case(p)
    q = tmp_path / "broken.json"
    q.write_text("{\"name\": ")
    with pytest.raises(CaseDataError, match="invalid JSON at line 1"):
        load_case(q)


# --- random corruption of a valid file: never an unhandled exception ---------------

_values = st.one_of(st.none(), st.booleans(), st.integers(-10, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
                    st.lists(st.integers(), max_size=2), st.dictionaries(st.text(max_size=3),
                                                                         st.integers(),
                                                                         max_size=2))


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_random_corruption_never_raises_unhandled(base_dict, data):
    d = copy.deepcopy(base_dict)
    paths = [p for p in _paths(d) if p]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        obj = d
        try:
            for key in path[:-1]:
                obj = obj[key]
            action = data.draw(st.sampled_from(["set", "delete"]))
            if action == "delete":
                del obj[path[-1]]
            else:
                obj[path[-1]] = data.draw(_values)
        except (KeyError, IndexError, TypeError):
            continue
    try:
        case_from_dict(d)
    except CaseDataError:
        pass


@settings(max_examples=150, deadline=None)
@given(text=st.text(max_size=300))
def test_random_text_files_never_raise_unhandled(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("fuzz") / "x.toml"
    p.write_text(text, encoding="utf-8")
    try:
        load_case(p)
    except CaseDataError:
        pass


def test_json_and_toml_carry_the_same_tables():
    c = cases.load("kundur")
    assert tomllib.loads(dumps_case(c)) == json.loads(dumps_case(c, fmt="json"))
