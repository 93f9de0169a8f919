"""Case, design and results-folder files that are too deep, too big or damaged: one
``CaseDataError`` line naming the file, never a ``RecursionError`` or a pandas traceback."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth import cases
from pssynth.assess.design import Design, DesignFileError
from pssynth.assess.sweep import RESULT_COLUMNS, SweepResult
from pssynth.errors import CaseDataError
from pssynth.powersys.casefile import (MAX_NESTING, dumps_case, load_case,
                                       parse_structured, read_text_limited)
from pssynth.powersys.models.pss import PssController

DEPTHS = [MAX_NESTING + 1, 1000, 200_000]


def _deep_json(n: int) -> str:
    return '{"format": "pssynth-case", "x": ' + "[" * n + "]" * n + "}"


@pytest.mark.parametrize("n", DEPTHS)
@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_deeply_nested_case_file_is_refused(tmp_path, n, suffix):
    p = tmp_path / f"deep{suffix}"
    p.write_text(_deep_json(n) if suffix == ".json" else "x = " + "[" * n + "]" * n + "\n")
    with pytest.raises(CaseDataError, match=rf"^{p}: case file nested deeper than "
                                            rf"{MAX_NESTING} levels"):
        load_case(p)


def test_deep_toml_dotted_tables_are_refused(tmp_path):
    p = tmp_path / "dotted.toml"
    p.write_text("[" + ".".join(["a"] * 3000) + "]\nx = 1\n")
    with pytest.raises(CaseDataError, match="nested deeper than"):
        load_case(p)


@pytest.mark.parametrize("n", DEPTHS)
def test_deeply_nested_design_file_is_refused(tmp_path, n):
    p = tmp_path / "deep.json"
    p.write_text("[" * n + "]" * n)
    with pytest.raises(DesignFileError, match=rf"^{p}: design file nested deeper"):
        Design.load(p)


def test_nesting_at_the_limit_is_accepted():
    text = "[" * MAX_NESTING + "]" * MAX_NESTING
    assert parse_structured(text, "x.json", fmt="json") is not None


def test_strings_with_brackets_do_not_count_as_nesting():
    text = json.dumps({"a": "[" * 500 + '\\"{' * 100})
    assert parse_structured(text, "x.json", fmt="json")["a"].startswith("[[")


def test_file_size_limit(tmp_path):
    p = tmp_path / "big.json"
    p.write_text("[" + "0," * 600 + "0]")
    with pytest.raises(CaseDataError, match=r"larger than the limit of 1000 bytes"):
        read_text_limited(p, "case file", max_bytes=1000)
    assert read_text_limited(p, "case file", max_bytes=10_000).startswith("[0,")


def test_binary_case_file(tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x00")
    with pytest.raises(CaseDataError, match=rf"^{p}: cannot read case file: not UTF-8"):
        load_case(p)


def test_the_built_in_case_still_round_trips(tmp_path):
    c = cases.load("two-area")
    for fmt in ("toml", "json"):
        p = tmp_path / f"c.{fmt}"
        p.write_text(dumps_case(c, fmt=fmt))
        assert load_case(p) == c


@st.composite
def nested(draw):
    """Random JSON nesting of lists/objects, sometimes past the limit."""
    depth = draw(st.integers(0, 3 * MAX_NESTING))
    opens = "".join(draw(st.sampled_from(["[", '{"k":'])) for _ in range(depth))
    closes = "".join("]" if o == "[" else "}" for o in
                     reversed([c for c in opens.replace('{"k":', "{")]))
    return opens + draw(st.sampled_from(["1", '"s"', "[]", "{}"])) + closes, depth


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(nested())
def test_fuzz_nesting_is_accepted_exactly_up_to_the_limit(tmp_path_factory, sample):
    text, depth = sample
    p = tmp_path_factory.mktemp("f") / "d.json"
    p.write_text(text)
    try:
        Design.load(p)
    except DesignFileError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(str(p))
        inner = text.endswith(("[]]", "{}]", "[]}", "{}}")) or text in ("[]", "{}")
        assert ("nested deeper" in msg) == (depth + inner > MAX_NESTING)


# ---------------------------------------------------------------- results folder


@pytest.fixture(scope="module")
def good_folder(tmp_path_factory):
    """A complete results folder in the layout 'pssynth assess' writes (2 rows)."""
    rows = []
    for des in ("no PSS", "manual"):
        r = {c: 0.5 for c in RESULT_COLUMNS}
        r.update(scenario="base/intact", topology="intact", disturbance="fault bus 6",
                 design=des, status="ok", reason="", is_base=True, settled=True,
                 sim_t_end_s=1.0, sim_steps=100)
        rows.append(r)
    t = np.round(np.arange(0, 1.0001, 0.01), 10)
    trajs = pd.concat([pd.DataFrame({"t_s": t, "G1.Pg": 7.0 + 0 * t, "G2.Pg": 7.0 + 0 * t,
                                     "G2.omega": 1.0 + 0 * t}).assign(
        scenario="base/intact", design=d) for d in ("no PSS", "manual")], ignore_index=True)
    trajs = trajs[["scenario", "design", "t_s", "G1.Pg", "G2.Pg", "G2.omega"]]
    k = {g: PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154, t2_s=0.033)
         for g in ("G1", "G2", "G3", "G4")}
    settings_ = {"format": "pssynth-sweep", "version": 1, "case": "two-area",
                 "designs": ["no PSS", "manual"], "baseline": "no PSS",
                 "base_point": {"scenario": "base/intact", "description": "base"},
                 "scenarios": ["base/intact"], "n_tasks": 2, "t_end_s": 1.0, "step_s": 0.01,
                 "wall_s": 1.0, "executor": "serial", "observed_generator": "G2",
                 "versions": {}}
    res = SweepResult(table=pd.DataFrame(rows), settings=settings_, trajectories=trajs,
                      designs=(Design(method="manual", case="two-area", controllers=k,
                                      label="manual"),))
    d = tmp_path_factory.mktemp("res") / "res"
    res.save(d)
    return d


def _copy(src, tmp_path):
    import shutil

    dst = tmp_path / "res"
    shutil.copytree(src, dst)
    return dst


def test_good_folder_loads(good_folder):
    r = SweepResult.load(good_folder)
    assert len(r.table) == 2 and set(r.trajectories["design"]) == {"no PSS", "manual"}


def test_trajectories_without_the_observed_generator_are_refused(good_folder, tmp_path):
    from pssynth.assess.folders import seal_folder

    d = _copy(good_folder, tmp_path)
    p = d / "trajectories.csv"
    p.write_text(p.read_text().replace("G2.omega", "G3.omega", 1))
    seal_folder(d)
    with pytest.raises(CaseDataError, match=r"trajectories\.csv: missing column\(s\) "
                       r"\['G2\.omega'\] of the observed generator G2"):
        SweepResult.load(d)


def _csv(d) -> str:
    return (d / "results.csv").read_text()


CSV_EDITS = [
    ("empty", lambda d: "", "not a readable CSV table"),
    ("header only", lambda d: _csv(d).splitlines()[0] + "\n", "expected 2 rows"),
    ("truncated", lambda d: _csv(d)[: len(_csv(d)) // 2 + 40], None),
    ("one row dropped", lambda d: "\n".join(_csv(d).splitlines()[:2]) + "\n",
     "expected 2 rows"),
    ("re-columned", lambda d: _csv(d).replace("status", "state", 1), "missing column"),
    ("text in a number", lambda d: _csv(d).replace("0.5", "abc", 1), "expected numbers"),
    ("unknown status", lambda d: _csv(d).replace(",ok,", ",fine,"), "column status"),
    ("binary", lambda d: "\x00\x01\x02\x03", None),
]


@pytest.mark.parametrize("label, edit, needle", CSV_EDITS, ids=[c[0] for c in CSV_EDITS])
def test_damaged_results_csv_names_the_file(good_folder, tmp_path, label, edit, needle):
    d = _copy(good_folder, tmp_path)
    (d / "results.parquet").unlink(missing_ok=True)
    (d / "results.csv").write_text(edit(d))
    with pytest.raises(CaseDataError) as info:
        SweepResult.load(d)
    msg = str(info.value)
    assert msg.startswith(str(d / "results.csv")) and "\n" not in msg
    if needle:
        assert needle in msg


SETTINGS_EDITS = [
    ("a list", lambda s: [1, 2], "expected a JSON object"),
    ("no base_point", lambda s: {k: v for k, v in s.items() if k != "base_point"},
     "base_point: expected an object, got missing"),
    ("t_end_s text", lambda s: {**s, "t_end_s": "long"}, "t_end_s: expected a number"),
    ("t_end_s negative", lambda s: {**s, "t_end_s": -1}, "t_end_s: expected a positive"),
    ("n_tasks float", lambda s: {**s, "n_tasks": 2.5}, "n_tasks: expected an integer"),
    ("case a bool", lambda s: {**s, "case": True}, "case: expected text"),
    ("base_point scenario", lambda s: {**s, "base_point": {"scenario": 3}},
     "base_point.scenario"),
    ("wrong format", lambda s: {**s, "format": "pssynth-case"}, "format: expected"),
    ("designs of numbers", lambda s: {**s, "designs": [1, 2]}, "designs: expected a list"),
]


@pytest.mark.parametrize("label, edit, needle", SETTINGS_EDITS,
                         ids=[c[0] for c in SETTINGS_EDITS])
def test_bad_settings_names_the_file_and_key(good_folder, tmp_path, label, edit, needle):
    d = _copy(good_folder, tmp_path)
    s = json.loads((d / "settings.json").read_text())
    (d / "settings.json").write_text(json.dumps(edit(s)))
    with pytest.raises(CaseDataError) as info:
        SweepResult.load(d)
    assert str(info.value).startswith(str(d / "settings.json"))
    assert needle in str(info.value)


def test_settings_from_another_run_with_more_designs(good_folder, tmp_path):
    d = _copy(good_folder, tmp_path)
    s = json.loads((d / "settings.json").read_text())
    s["designs"] = ["no PSS", "manual", "static"]
    (d / "settings.json").write_text(json.dumps(s))
    with pytest.raises(CaseDataError, match="do not match settings.json"):
        SweepResult.load(d)


TRAJ_EDITS = [
    ("binary", lambda t: "\x00\xff" * 50, "not UTF-8"),
    ("NUL bytes", lambda t: t[:300] + "\x00" * 64, "binary data"),
    ("truncated", lambda t: "\n".join(t.splitlines()[:150]) + "\n", "ends at t ="),
    ("cut mid-line", lambda t: t[: len(t) - 7], None),
    ("no t_s", lambda t: t.replace("t_s", "time", 1), "missing column"),
    ("text value", lambda t: t.replace("7,", "x,", 1), "expected a number"),
    ("empty", lambda t: "", "not a readable CSV"),
]


@pytest.mark.parametrize("label, edit, needle", TRAJ_EDITS, ids=[c[0] for c in TRAJ_EDITS])
def test_damaged_trajectories_names_the_file(good_folder, tmp_path, label, edit, needle):
    d = _copy(good_folder, tmp_path)
    p = d / "trajectories.csv"
    p.write_bytes(edit(p.read_text()).encode("utf-8", "surrogateescape")
                  if label != "binary" else b"\x00\xff" * 50)
    with pytest.raises(CaseDataError) as info:
        SweepResult.load(d)
    assert str(info.value).startswith(str(p))
    if needle:
        assert needle in str(info.value)


def test_parquet_without_pyarrow_falls_back_to_the_csv(good_folder, tmp_path, monkeypatch):
    import builtins

    from pssynth.assess.folders import seal_folder

    d = _copy(good_folder, tmp_path)
    (d / "results.parquet").write_bytes(b"PAR1 not really")
    seal_folder(d)                   # as if the run had written it so: the manifest holds
    real = builtins.__import__

    def no_pyarrow(name, *a, **k):
        if name == "pyarrow" or name.startswith("pyarrow."):
            raise ImportError("No module named 'pyarrow'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    assert len(SweepResult.load(d).table) == 2          # the CSV is the same table
    (d / "results.csv").unlink()
    seal_folder(d)
    with pytest.raises(CaseDataError, match=r'needs pyarrow.*pip install "pssynth\[parquet\]"'):
        SweepResult.load(d)


def test_corrupt_parquet_names_the_file(good_folder, tmp_path):
    pytest.importorskip("pyarrow")
    d = _copy(good_folder, tmp_path)
    (d / "results.parquet").write_bytes(b"PAR1 garbage")
    with pytest.raises(CaseDataError, match=rf"^{d / 'results.parquet'}: not a readable"):
        SweepResult.load(d)


# ---------------------------------------------------------------- absurd designs


def _design_dict(**over):
    k = PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154, t2_s=0.033)
    d = Design(method="manual", case="two-area", controllers={"G1": k}).to_dict()
    d["controllers"]["G1"].update(over)
    return d


@pytest.mark.parametrize("over, needle", [
    ({"D": [[1e300]]}, "controllers.G1.D: expected entries of magnitude at most"),
    ({"tw_s": 1e-300}, "controllers.G1.tw_s: expected a washout time constant"),
    ({"tw_s": 1e300}, "tw_s"),
    ({"A": [[-1e200]]}, "controllers.G1.A"),
    ({"B": [[1e12]]}, "controllers.G1.B"),
])
def test_design_with_absurd_numbers_is_refused_when_loaded(tmp_path, over, needle):
    p = tmp_path / "d.json"
    p.write_text(json.dumps(_design_dict(**over)))
    with pytest.raises(DesignFileError) as info:
        Design.load(p)
    assert str(info.value).startswith(str(p)) and needle in str(info.value)


def test_absurd_design_exits_2_in_the_cli(tmp_path):
    from typer.testing import CliRunner

    from pssynth.cli import app

    p = tmp_path / "d.json"
    p.write_text(json.dumps(_design_dict(D=[[1e300]])))
    r = CliRunner().invoke(app, ["modes", "two-area", "--design", str(p)])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "D: expected" in r.output


@settings(max_examples=100, deadline=None)
@given(tw=st.floats(allow_nan=True, allow_infinity=True),
       dd=st.floats(allow_nan=True, allow_infinity=True))
def test_fuzz_design_numbers_load_only_when_plausible(tmp_path_factory, tw, dd):
    from pssynth.assess.design import MAX_GAIN, TW_RANGE_S

    p = tmp_path_factory.mktemp("f") / "d.json"
    d = _design_dict(tw_s=tw, D=[[dd]])
    p.write_text(json.dumps(d))   # NaN/inf as JSON's NaN/Infinity literals
    ok = (np.isfinite(tw) and TW_RANGE_S[0] <= tw <= TW_RANGE_S[1]
          and np.isfinite(dd) and abs(dd) <= MAX_GAIN)
    try:
        got = Design.load(p)
    except DesignFileError as exc:
        assert not ok, exc
        assert "\n" not in str(exc)
    else:
        assert ok and got.controllers["G1"].tw_s == tw
