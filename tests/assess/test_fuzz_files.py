"""Fuzzing of the design-file loader, the results-folder reader and the manifest reader:
whatever the bytes, they load or raise a one-line CaseDataError, never anything else."""

from __future__ import annotations

import copy
import json
import shutil

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth import cases
from pssynth.assess.design import Design
from pssynth.assess.folders import FolderError, read_manifest, seal_folder
from pssynth.assess.sweep import RESULT_COLUMNS, SweepResult
from pssynth.errors import CaseDataError
from pssynth.powersys.models.pss import PssController

FUZZ = settings(max_examples=120, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
#: Values put into a JSON tree: every JSON type, extremes and the wrong shapes.
VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**30, 10**30)
    | st.floats(allow_nan=False, allow_infinity=False) | st.sampled_from(
        ["", "inf", "-inf", "nan", "G1", "two-area", "0" * 64, "pssynth-design"])
    | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                  max_size=4),
    max_leaves=12)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw, tree):
    """``tree`` with one to four values replaced, deleted or wrapped in a list."""
    d = copy.deepcopy(tree)
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(d) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        obj = d
        for key in path[:-1]:
            obj = obj[key]
        op = draw(st.sampled_from(["set", "delete", "wrap"]))
        if op == "delete":
            del obj[path[-1]]
        elif op == "wrap":
            obj[path[-1]] = [obj[path[-1]]]
        else:
            obj[path[-1]] = draw(VALUES)
    return d


def _one_line_error(fn):
    try:
        return fn()
    except CaseDataError as exc:
        assert "\n" not in str(exc)
        return None


# ------------------------------------------------------------------ design files

@pytest.fixture(scope="module")
def design_dict():
    k = {g: PssController(tw_s=1.4, A=np.array([[-3.0, 1.0], [0.0, -30.0]]),
                          B=np.array([[0.0], [1.0]]), C=np.array([[2.0, 0.5]]),
                          D=np.array([[0.3]]), vs_min=-0.1, vs_max=0.1)
         for g in ("G1", "G2", "G3", "G4")}
    d = Design(method="manual", case="two-area", controllers=k,
               parameters={"G1": {"K": 0.3}}, certificate={"certified": True},
               settings={"x": 1}, log=({"iter": 1},), timings={"total_s": 1.0})
    return d.with_case_identity(cases.load("two-area")).to_dict()


@FUZZ
@given(data=st.data())
def test_fuzz_mutated_design_files(tmp_path_factory, design_dict, data):
    p = tmp_path_factory.mktemp("des") / "d.json"
    p.write_text(json.dumps(data.draw(mutated(design_dict)), allow_nan=False))
    d = _one_line_error(lambda: Design.load(p))
    if d is not None:                      # what loads is usable: on the case or refused
        c = cases.load("two-area")
        _one_line_error(lambda: d.check_generators([g.name for g in c.generators]))
        _one_line_error(lambda: d.check_case(c))
        for k in d.controllers.values():
            assert np.all(np.isfinite(k.A)) and 1e-3 <= k.tw_s <= 1e4


@FUZZ
@given(raw=st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_fuzz_random_bytes_as_a_design_file(tmp_path_factory, raw):
    p = tmp_path_factory.mktemp("des") / "d.json"
    p.write_bytes(raw)
    _one_line_error(lambda: Design.load(p))


# ------------------------------------------------------------------ results folders

@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    rows = []
    for des in ("no PSS", "manual"):
        r = {c: 0.5 for c in RESULT_COLUMNS}
        r.update(scenario="base/intact", topology="intact", disturbance="fault bus 6",
                 design=des, status="ok", reason="", is_base=True, settled=True,
                 sim_t_end_s=0.2, sim_steps=20)
        rows.append(r)
    t = np.round(np.arange(0, 0.20001, 0.01), 10)
    trajs = pd.concat([pd.DataFrame({"t_s": t, "G2.Pg": 7.0 + t, "G2.omega": 1.0 + 0 * t})
                       .assign(scenario="base/intact", design=d) for d in ("no PSS", "manual")],
                      ignore_index=True)[["scenario", "design", "t_s", "G2.Pg", "G2.omega"]]
    settings_ = {"format": "pssynth-sweep", "version": 1, "case": "two-area",
                 "designs": ["no PSS", "manual"], "baseline": "no PSS",
                 "base_point": {"scenario": "base/intact", "description": "base"},
                 "scenarios": ["base/intact"], "n_tasks": 2, "t_end_s": 0.2, "step_s": 0.01,
                 "wall_s": 1.0, "executor": "serial", "observed_generator": "G2",
                 "versions": {}}
    k = {"G1": PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154, t2_s=0.033)}
    res = SweepResult(table=pd.DataFrame(rows), settings=settings_, trajectories=trajs,
                      designs=(Design(method="manual", case="two-area", controllers=k,
                                      label="manual"),))
    d = tmp_path_factory.mktemp("res") / "res"
    res.save(d)
    (d / "results.parquet").unlink(missing_ok=True)     # the CSV is the table read
    seal_folder(d)
    assert len(SweepResult.load(d).table) == 2
    return d


@st.composite
def corrupted_text(draw, text: str) -> str:
    """``text`` with lines dropped, duplicated or cut, or characters replaced."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            lines = [""]
        k = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["drop", "dup", "cut", "char", "field"]))
        if op == "drop":
            del lines[k]
        elif op == "dup":
            lines.insert(k, lines[k])
        elif op == "cut":
            lines[k] = lines[k][:draw(st.integers(0, len(lines[k])))]
        elif op == "char":
            pos = draw(st.integers(0, len(lines[k])))
            lines[k] = lines[k][:pos] + draw(st.text(",\"x0-.e\x00é", min_size=1,
                                                     max_size=3)) + lines[k][pos + 1:]
        else:
            parts = lines[k].split(",")
            j = draw(st.integers(0, len(parts) - 1))
            parts[j] = draw(st.sampled_from(["", "nan", "inf", "-1", "1e400", "ok",
                                             "unstable-transient", "True", "x"]))
            lines[k] = ",".join(parts)
    return "\n".join(lines) + "\n"


@FUZZ
@given(data=st.data(), which=st.sampled_from(["results.csv", "trajectories.csv",
                                              "settings.json", "case-missing"]))
def test_fuzz_damaged_results_folders(tmp_path_factory, folder, data, which):
    d = tmp_path_factory.mktemp("f") / "res"
    shutil.copytree(folder, d)
    if which == "settings.json":
        s = json.loads((d / which).read_text())
        (d / which).write_text(json.dumps(data.draw(mutated(s))))
    elif which == "case-missing":
        (d / "designs" / "00-manual.json").write_text(
            json.dumps(data.draw(mutated(json.loads(
                (folder / "designs" / "00-manual.json").read_text())))))
    else:
        (d / which).write_text(data.draw(corrupted_text((d / which).read_text())))
    seal_folder(d)          # the content, not the manifest, is what is fuzzed here
    res = _one_line_error(lambda: SweepResult.load(d))
    if res is not None:
        assert set(res.table["design"]) <= set(res.settings["designs"])


@FUZZ
@given(data=st.data())
def test_fuzz_manifests(tmp_path_factory, folder, data):
    d = tmp_path_factory.mktemp("m") / "res"
    shutil.copytree(folder, d)
    man = json.loads((d / "manifest.json").read_text())
    (d / "manifest.json").write_text(json.dumps(data.draw(mutated(man))))
    try:
        read_manifest(d)
        SweepResult.load(d)
    except FolderError as exc:
        assert "\n" not in str(exc)
    except CaseDataError as exc:
        assert "\n" not in str(exc)
