"""Output folders: claimed, cleared of what an earlier run owned, sealed by a manifest
written last; a results folder that does not match its manifest is refused; the
kill-and-reuse scenario."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from pssynth.assess import folders
from pssynth.assess.design import Design
from pssynth.assess.folders import (MANIFEST, FolderError, claim_folder, read_manifest,
                                    seal_folder, verify_folder)
from pssynth.assess.sweep import RESULT_COLUMNS, SweepResult
from pssynth.cli import app
from pssynth.powersys.models.pss import PssController

runner = CliRunner()


def _tree(d) -> list[str]:
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file())


# ------------------------------------------------------------------ claim and seal

def test_claim_seal_and_reclaim(tmp_path):
    d = claim_folder(tmp_path / "out")
    man = read_manifest(d)
    assert man["complete"] is False and _tree(d) == [MANIFEST]
    (d / "a.csv").write_text("1,2\n")
    (d / "sub").mkdir()
    (d / "sub" / "b.json").write_text("{}")
    seal_folder(d)
    man = read_manifest(d)
    assert man["complete"] is True
    assert {e["path"]: e["bytes"] for e in man["files"]} == {"a.csv": 4, "sub/b.json": 2}
    import hashlib
    assert man["listed"]["a.csv"][1] == hashlib.sha256(b"1,2\n").hexdigest()
    claim_folder(d)                              # a rerun clears what the last one owned
    assert _tree(d) == [MANIFEST] and not (d / "sub").exists()


def test_a_foreign_non_empty_folder_is_refused_and_left_alone(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FolderError, match=r"not empty and no pssynth run wrote it \(no "
                       r"manifest\.json; it holds notes\.txt\)"):
        claim_folder(tmp_path)
    assert _tree(tmp_path) == ["notes.txt"]
    f = tmp_path / "notes.txt"
    with pytest.raises(FolderError, match="found a file"):
        claim_folder(f)


def test_files_the_manifest_does_not_list_stop_the_clearing(tmp_path):
    d = claim_folder(tmp_path / "out")
    (d / "a.csv").write_text("x")
    seal_folder(d)
    (d / "mine.txt").write_text("keep me")
    with pytest.raises(FolderError, match=r"did not list in manifest\.json \(mine\.txt\)"):
        claim_folder(d)
    assert _tree(d) == ["a.csv", MANIFEST, "mine.txt"]       # nothing deleted


def test_an_interrupted_run_is_cleared_whole(tmp_path):
    d = claim_folder(tmp_path / "out")
    (d / "results.csv").write_text("x")
    (d / ".results.csv.abc.tmp").write_text("half")      # a killed writer's leftover
    claim_folder(d)
    assert _tree(d) == [MANIFEST]


@pytest.mark.parametrize("bad", ["../victim.txt", "/etc/passwd", "a/../../victim.txt", ""])
def test_a_crafted_manifest_cannot_delete_outside_the_folder(tmp_path, bad):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    d = tmp_path / "out"
    d.mkdir()
    (d / MANIFEST).write_text(json.dumps({"format": "pssynth-manifest", "version": 1,
                                          "complete": True, "files": [
                                              {"path": bad, "bytes": 8, "sha256": "0"}]}))
    with pytest.raises(FolderError, match="manifest"):
        claim_folder(d)
    assert victim.read_text() == "precious"


@pytest.mark.parametrize("text, needle", [
    ("{not json", "invalid JSON"),
    ('{"format": "pssynth-case"}', "format: expected 'pssynth-manifest'"),
    ('{"format": "pssynth-manifest", "version": 1, "complete": "yes"}', "'complete' true"),
    ('{"format": "pssynth-manifest", "version": 1, "complete": true, "files": [3]}',
     "entries {path, bytes, sha256}"),
    ("[" * 100 + "]" * 100, "nested deeper"),
])
def test_malformed_manifests_are_one_line_errors(tmp_path, text, needle):
    (tmp_path / MANIFEST).write_text(text)
    with pytest.raises(FolderError) as info:
        claim_folder(tmp_path)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_verify_names_the_file_that_does_not_match(tmp_path):
    d = claim_folder(tmp_path / "out")
    (d / "a.csv").write_text("12345")
    (d / "b.csv").write_text("xyz")
    seal_folder(d)
    verify_folder(d, ["a.csv"], rerun="x")
    (d / "a.csv").write_text("12346")                    # same size, other content
    with pytest.raises(FolderError, match=r"a\.csv: does not match manifest\.json \(its "
                       "SHA-256 differs"):
        verify_folder(d, ["a.csv"], rerun="x")
    (d / "a.csv").write_text("1")
    with pytest.raises(FolderError, match=r"a\.csv: does not match manifest\.json \(1 bytes, "
                       r"the run wrote 5\)"):
        verify_folder(d, [], rerun="x")
    (d / "a.csv").unlink()
    with pytest.raises(FolderError, match=r"a\.csv: listed in manifest\.json but missing"):
        verify_folder(d, [], rerun="x")
    with pytest.raises(FolderError, match=r"c\.csv: not listed in manifest\.json"):
        verify_folder(d, ["c.csv"], rerun="x")


# ------------------------------------------------------------------ results folders

def _result(designs: tuple[str, ...]) -> SweepResult:
    names = ("no PSS",) + designs
    rows = []
    for des in names:
        r = {c: 0.5 for c in RESULT_COLUMNS}
        r.update(scenario="base/intact", topology="intact", disturbance="fault bus 6",
                 design=des, status="ok", reason="", is_base=True, settled=True,
                 sim_t_end_s=1.0, sim_steps=100)
        rows.append(r)
    t = np.round(np.arange(0, 1.0001, 0.01), 10)
    cols = {f"{g}.{q}": (7.0 if q == "Pg" else 1.0) + 0 * t
            for g in ("G1", "G2", "G3", "G4") for q in ("Pg", "omega")}
    trajs = pd.concat([pd.DataFrame({"t_s": t, **cols}).assign(
        scenario="base/intact", design=n) for n in names], ignore_index=True)
    k = {g: PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154, t2_s=0.033)
         for g in ("G1", "G2", "G3", "G4")}
    settings = {"format": "pssynth-sweep", "version": 1, "case": "two-area",
                "designs": list(names), "baseline": "no PSS",
                "base_point": {"scenario": "base/intact", "description": "base"},
                "scenarios": ["base/intact"], "n_tasks": len(names), "t_end_s": 1.0,
                "step_s": 0.01, "wall_s": 1.0, "executor": "serial",
                "observed_generator": "G2", "versions": {}}
    return SweepResult(table=pd.DataFrame(rows), settings=settings,
                       trajectories=trajs[["scenario", "design", "t_s", *cols]],
                       designs=tuple(Design(method="manual", case="two-area", controllers=k,
                                            label=n) for n in designs))


def _no_pyarrow(monkeypatch):
    import builtins

    real = builtins.__import__

    def imp(name, *a, **k):
        if name == "pyarrow" or name.startswith("pyarrow."):
            raise ImportError("No module named 'pyarrow'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", imp)


def test_kill_and_reuse(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    import pssynth.assess.sweep as sweep_mod

    d = tmp_path / "res"
    # run 1: two designs, with the parquet table
    _result(("static", "nbo")).save(d)
    assert {"results.parquet", "designs/00-static.json", "designs/01-nbo.json",
            MANIFEST} <= set(_tree(d))
    SweepResult.load(d)
    # run 2, killed between results.csv and settings.json
    real = sweep_mod.atomic_write_text

    def killer(path, text, *a, **k):
        if str(path).endswith("settings.json"):
            raise KeyboardInterrupt
        return real(path, text, *a, **k)

    monkeypatch.setattr(sweep_mod, "atomic_write_text", killer)
    with pytest.raises(KeyboardInterrupt):
        _result(("tune",)).save(d)
    monkeypatch.setattr(sweep_mod, "atomic_write_text", real)
    left = _tree(d)
    assert "settings.json" not in left and "results.csv" in left
    assert not [f for f in left if f.endswith(".tmp")]             # no temporary files
    assert [f for f in left if f.startswith("designs/")] == ["designs/00-tune.json"]
    assert "results.parquet" in left and read_manifest(d)["complete"] is False   # run 2's
    with pytest.raises(FolderError, match=r"did not finish"):
        SweepResult.load(d)
    r = runner.invoke(app, ["report", str(d), "-o", str(tmp_path / "rep")])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "did not finish" in lines[0] and str(d) in lines[0]
    assert not (tmp_path / "rep").exists()
    # run 3 into the same folder, without pyarrow: a clean folder
    _no_pyarrow(monkeypatch)
    _result(("tune",)).save(d)
    assert _tree(d) == sorted(["designs/00-tune.json", MANIFEST, "results.csv",
                               "settings.json", "trajectories.csv"])    # nothing stale
    back = SweepResult.load(d)
    assert [x.name for x in back.designs] == ["tune"]
    assert back.settings["designs"] == ["no PSS", "tune"]


def test_a_folder_without_or_with_a_stale_manifest_is_refused(tmp_path):
    d = tmp_path / "res"
    _result(("static",)).save(d)
    # an older writer replaced the table after the manifest: same layout, other numbers
    csv = (d / "results.csv").read_text().replace("0.5", "0.25")
    (d / "results.csv").write_text(csv)
    (d / "results.parquet").unlink(missing_ok=True)
    with pytest.raises(FolderError, match=rf"^{d / 'results.csv'}: does not match "
                       r"manifest\.json"):
        SweepResult.load(d)
    (d / MANIFEST).unlink()
    with pytest.raises(FolderError, match=r"no manifest\.json: the run that wrote this "
                       "folder did not finish"):
        SweepResult.load(d)
    assert len(SweepResult.load(d, check_manifest=False).table) == 2


def test_a_stale_design_file_left_beside_is_refused(tmp_path):
    d = tmp_path / "res"
    _result(("static",)).save(d)
    (d / "designs" / "07-old.json").write_text((d / "designs" / "00-static.json").read_text())
    with pytest.raises(FolderError, match=r"07-old\.json: not listed in manifest\.json"):
        SweepResult.load(d)


def test_report_cli_checks_claims_and_seals(tmp_path):
    d = tmp_path / "res"
    _result(("static",)).save(d)
    rep = tmp_path / "rep"
    r = runner.invoke(app, ["report", str(d), "-o", str(rep)])
    assert r.exit_code == 0, r.output
    man = read_manifest(rep)
    assert man["complete"] and "index.html" in man["listed"]
    (rep / "stale.png").write_bytes(b"x")
    r = runner.invoke(app, ["report", str(d), "-o", str(rep)])
    assert r.exit_code == 2 and "stale.png" in r.output           # not ours: refused
    (rep / "stale.png").unlink()
    r = runner.invoke(app, ["report", str(d), "-o", str(rep)])
    assert r.exit_code == 0
    r = runner.invoke(app, ["report", str(d), "-o", str(d)])
    assert r.exit_code == 2 and "must not be the results folder" in r.output
    assert read_manifest(d)["complete"]                          # the results untouched


def test_assess_refuses_a_foreign_folder_before_the_run(tmp_path):
    (tmp_path / "thesis.tex").write_text("mine")
    r = runner.invoke(app, ["assess", "two-area", "-o", str(tmp_path), "--sweep", "none",
                            "--topology", "intact", "--t-end", "2"])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "thesis.tex" in lines[0] and "no pssynth run wrote it" in lines[0]
    assert _tree(tmp_path) == ["thesis.tex"]


def test_demo_refuses_a_foreign_folder_before_any_design(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    r = runner.invoke(app, ["demo", "--quick", "-o", str(tmp_path)])
    assert r.exit_code == 2 and "keep.txt" in r.output
    assert _tree(tmp_path) == ["keep.txt"]


def test_assess_rerun_into_the_same_folder_leaves_no_stale_design(tmp_path):
    """The CLI end to end: a second assess with fewer designs, then report."""
    from pssynth import cases

    c = cases.load("two-area")
    paths = []
    for name, gain in (("a", 2.0), ("b", 1.0)):
        k = {g: PssController.lead_lag(tw_s=1.4, k=gain, t1_s=0.154, t2_s=0.033)
             for g in ("G1", "G2", "G3", "G4")}
        paths.append(str(Design(method="manual", case="two-area", controllers=k,
                                label=name).with_case_identity(c).save(tmp_path / f"{name}.json")))
    out = tmp_path / "res"
    base = ["assess", "two-area", "--sweep", "none", "--topology", "intact", "--t-end", "2",
            "--workers", "1", "-o", str(out)]
    r = runner.invoke(app, base[:2] + paths + base[2:])
    assert r.exit_code == 0, r.output
    assert {"designs/00-a.json", "designs/01-b.json"} <= set(_tree(out))
    r = runner.invoke(app, base[:2] + paths[1:] + base[2:])
    assert r.exit_code == 0, r.output
    assert [f for f in _tree(out) if f.startswith("designs/")] == ["designs/00-b.json"]
    assert set(read_manifest(out)["listed"]) == set(_tree(out)) - {MANIFEST}
    r = runner.invoke(app, ["report", str(out), "-o", str(tmp_path / "rep")])
    assert r.exit_code == 0, r.output
