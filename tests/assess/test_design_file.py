"""Design files: round trip, atomic write, validation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pssynth.assess.design import Design, DesignFileError
from pssynth.powersys.models.pss import PssController


def _design():
    ks = {g: PssController.lead_lag(tw_s=1.4, k=k, t1_s=0.154, t2_s=0.033)
          for g, k in zip(("G1", "G2", "G3", "G4"), (0.65, 4.9, 4.4, 0.25))}
    return Design(method="static", case="two-area", controllers=ks,
                  parameters={g: {"K": float(k.dc_gain)} for g, k in ks.items()},
                  certificate={"certified": True, "xi": [1.2, 1.1, 1.3, 1.05],
                               "spectral_abscissa": -0.3})


def test_round_trip(tmp_path):
    d = _design()
    p = d.save(tmp_path / "d.json")
    e = Design.load(p)
    assert e.method == "static" and e.certified is True
    for g in d.controllers:
        a, b = d.controllers[g], e.controllers[g]
        for m in ("A", "B", "C", "D"):
            np.testing.assert_array_equal(np.atleast_2d(getattr(a, m)), np.atleast_2d(getattr(b, m)))
        assert a.tw_s == b.tw_s
    assert "numpy" in e.versions


@pytest.mark.parametrize("mutate,needle", [
    (lambda d: d.update(format="other"), "format"),
    (lambda d: d.update(version=7), "version"),
    (lambda d: d.pop("controllers"), "controllers"),
    (lambda d: d["controllers"]["G1"].pop("tw_s"), "tw_s"),
    (lambda d: d["controllers"]["G1"].update(tw_s=-1.0), "tw_s"),
    (lambda d: d["controllers"]["G1"].update(A=[[1.0, 2.0]]), "controllers.G1"),
    (lambda d: d["controllers"]["G1"].update(D="x"), "controllers.G1"),
    (lambda d: d.update(method=3), "method"),
    (lambda d: d.update(log={}), "log"),
])
def test_malformed_design_files(tmp_path, mutate, needle):
    data = _design().to_dict()
    mutate(data)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data))
    with pytest.raises(DesignFileError) as info:
        Design.load(p)
    assert needle in str(info.value)


def test_unknown_generator_is_rejected():
    with pytest.raises(DesignFileError, match="G9"):
        Design(method="x", case="c", controllers={"G9": PssController(tw_s=1.0)}
               ).check_generators(["G1"])


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import pssynth.powersys.casefile as cf

    d = _design()
    target = tmp_path / "d.json"

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(cf.os, "replace", boom)
    with pytest.raises(OSError):
        d.save(target)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []
