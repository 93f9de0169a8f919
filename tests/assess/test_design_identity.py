"""Design files record the case they were made on (name + SHA-256 of the data) and are
refused on another case, or on changed data, unless forced."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from typer.testing import CliRunner

from pssynth import cases
from pssynth.assess.design import Design, DesignCaseMismatchError, DesignFileError
from pssynth.cli import app
from pssynth.powersys.casefile import case_data_sha256, case_identity, load_case, save_case
from pssynth.powersys.models.pss import PssController

runner = CliRunner()
GENS = ("G1", "G2", "G3", "G4")


def _design(case_name: str | None = "two-area") -> Design:
    k = {g: PssController.lead_lag(tw_s=1.4, k=2.0, t1_s=0.154, t2_s=0.033) for g in GENS}
    d = Design(method="manual", case=case_name or "two-area", controllers=k)
    return d.with_case_identity(cases.load(case_name)) if case_name else d


def _lines(r) -> list[str]:
    return [ln for ln in r.output.splitlines() if ln.startswith(("error:", "warning:"))]


# ------------------------------------------------------------------- the hash

@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_the_hash_survives_a_save_and_load(tmp_path, suffix):
    c = cases.load("two-area")
    c2 = load_case(save_case(c, tmp_path / f"c{suffix}"))
    assert case_data_sha256(c2) == case_data_sha256(c)
    h = case_data_sha256(c)
    assert len(h) == 64 and int(h, 16) >= 0


def test_the_hash_changes_when_the_case_data_change():
    c = cases.load("two-area")
    h = case_data_sha256(c)
    ln = c.lines[0]
    x_field = next(f for f in ("x_ohm_per_km", "x_pu") if getattr(ln, f, None) is not None)
    changed = replace(c, lines=(replace(ln, **{x_field: getattr(ln, x_field) * 1.001}),
                                *c.lines[1:]))
    assert case_data_sha256(changed) != h
    g = c.generators[1]
    assert case_data_sha256(replace(c, generators=(c.generators[0], replace(
        g, p_mw=g.p_mw + 1.0), *c.generators[2:]))) != h
    assert case_data_sha256(cases.with_load_model(c, "power")) != h
    assert case_data_sha256(cases.load("kundur")) != h
    assert case_data_sha256(cases.load("two-area-weak")) != h


def test_the_hash_ignores_name_description_and_the_standard_study():
    c = cases.load("two-area")
    h = case_data_sha256(c)
    assert case_data_sha256(replace(c, name="copy", description="renamed")) == h
    assert case_data_sha256(replace(c, study=replace(c.study, t_end_s=12.0,
                                                     fault_duration_s=0.1))) == h
    # the loads of the built-in case are constant impedance already
    assert case_data_sha256(cases.with_load_model(c, "impedance")) == h


# ------------------------------------------------------------------- the file

def test_the_identity_round_trips_and_a_bad_one_is_refused(tmp_path):
    d = _design()
    p = d.save(tmp_path / "d.json")
    assert Design.load(p).case_identity == case_identity(cases.load("two-area"))
    data = json.loads(p.read_text())
    for bad in ({"name": "two-area"}, {"name": "two-area", "sha256": "xyz"}, "two-area",
                {"name": 3, "sha256": "0" * 64}):
        data["case_identity"] = bad
        p.write_text(json.dumps(data))
        with pytest.raises(DesignFileError, match=r"case_identity: expected an object"):
            Design.load(p)


def test_check_case_api():
    d = _design()
    assert d.check_case(cases.load("two-area")) is None
    with pytest.raises(DesignCaseMismatchError, match=r"made for case 'two-area'.*given "
                       r"case 'kundur'"):
        d.check_case(cases.load("kundur"))
    assert "used all the same" in d.check_case(cases.load("kundur"), force=True)
    assert "records no case identity" in _design(None).check_case(cases.load("kundur"))


def test_run_design_records_the_case():
    from pssynth.assess.designs import run_design

    c = cases.load("two-area")
    d = run_design(c, "conventional")
    assert d.case_identity == case_identity(c)


# ------------------------------------------------------------------- the CLI

def test_a_two_area_design_is_refused_on_kundur(tmp_path):
    p = str(_design().save(tmp_path / "ta.json"))
    for args in (["modes", "kundur", "--design", p],
                 ["simulate", "kundur", "--design", p, "--t-end", "1"],
                 ["cct", "kundur", "--bus", "6", "--design", p],
                 ["assess", "kundur", p, "-o", str(tmp_path / "res"), "--sweep", "none"],
                 ["export", p, "--format", "dyr", "--case", "kundur", "-o",
                  str(tmp_path / "x.dyr")]):
        r = runner.invoke(app, args)
        assert r.exit_code == 2, (args, r.output)
        lines = _lines(r)
        assert len(lines) == 1 and lines[0].startswith(f"error: {p}: design made for case "
                                                       "'two-area'"), (args, r.output)
        assert "given case 'kundur'" in lines[0] and "--force-design" in lines[0]
    assert not (tmp_path / "res").exists() and not (tmp_path / "x.dyr").exists()


def test_forced_it_runs_with_a_warning(tmp_path):
    p = str(_design().save(tmp_path / "ta.json"))
    r = runner.invoke(app, ["modes", "kundur", "--design", p, "--force-design", "--json"])
    assert r.exit_code == 0, r.output
    assert "used all the same (forced)" in r.stderr
    r = runner.invoke(app, ["export", p, "--format", "dyr", "--case", "kundur", "-o",
                            str(tmp_path / "x.dyr"), "--force-design"])
    assert r.exit_code == 0 and (tmp_path / "x.dyr").exists()


def test_changed_data_of_the_same_case_are_refused(tmp_path):
    p = str(_design().save(tmp_path / "ta.json"))
    r = runner.invoke(app, ["modes", "two-area", "--design", p, "--load-model", "power"])
    assert r.exit_code == 2
    assert "the same name with other data" in _lines(r)[0]
    # an edited copy of the case file
    c = cases.load("two-area")
    g = c.generators[1]
    f = save_case(replace(c, generators=(c.generators[0], replace(g, p_mw=g.p_mw + 5),
                                         *c.generators[2:])), tmp_path / "edited.toml")
    r = runner.invoke(app, ["modes", str(f), "--design", p])
    assert r.exit_code == 2 and "other data" in _lines(r)[0]


def test_the_same_case_its_file_copy_and_its_operating_points_are_accepted(tmp_path):
    p = str(_design().save(tmp_path / "ta.json"))
    f = save_case(cases.load("two-area"), tmp_path / "copy.json")
    for args in (["modes", "two-area", "--design", p, "--json"],
                 ["modes", str(f), "--design", p, "--json"],
                 ["modes", "two-area", "--design", p, "--load-share", "0.3", "--outage",
                  "tie", "--json"]):
        r = runner.invoke(app, args)
        assert r.exit_code == 0 and not _lines(r), (args, r.output)


def test_an_old_design_file_is_accepted_with_a_warning(tmp_path):
    p = str(_design(None).save(tmp_path / "old.json"))
    assert "case_identity" not in json.loads(open(p).read())
    r = runner.invoke(app, ["modes", "two-area", "--design", p, "--json"])
    assert r.exit_code == 0
    lines = _lines(r)
    assert len(lines) == 1 and "records no case identity" in lines[0]


def test_the_design_command_records_the_case_as_read(tmp_path):
    out = tmp_path / "conv.json"
    r = runner.invoke(app, ["design", "two-area", "--method", "conventional",
                            "--load-share", "0.3", "-o", str(out)])
    assert r.exit_code == 0, r.output
    d = Design.load(out)
    assert d.case == "two-area@share=0.3"            # the operating point it was made at
    assert d.case_identity == case_identity(cases.load("two-area"))   # the case as read
    r = runner.invoke(app, ["modes", "kundur", "--design", str(out)])
    assert r.exit_code == 2 and "made for case 'two-area'" in r.output
