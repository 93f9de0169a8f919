"""Loss of synchronism in the simulate CSV: an ``in_synchronism`` column, 1 until the
time of detection and 0 from it on."""

from __future__ import annotations

import pandas as pd
from typer.testing import CliRunner

from pssynth.cli import app

runner = CliRunner()


def test_the_csv_records_loss_of_synchronism_and_its_time(tmp_path):
    csv = tmp_path / "lost.csv"
    r = runner.invoke(app, ["simulate", "two-area", "--fault", "6:1.0:0.8", "--t-end", "4",
                            "--csv", str(csv), "--allow-loss-of-synchronism"])
    assert r.exit_code == 0, r.output
    df = pd.read_csv(csv)
    assert list(df.columns)[-1] == "in_synchronism"
    col = df["in_synchronism"].to_numpy()
    assert set(col) == {0, 1}
    k = int((col == 0).argmax())
    assert (col[:k] == 1).all() and (col[k:] == 0).all()       # one switch, never back
    t_loss = df["t"].iloc[k]
    assert 1.0 < t_loss < 4.0
    # the time the table states is the time the column switches
    text = " ".join(r.output.split())
    assert f"t = {t_loss:.3f} s" in text


def test_a_short_fault_stays_in_synchronism_in_the_csv(tmp_path):
    csv = tmp_path / "ok.csv"
    r = runner.invoke(app, ["simulate", "two-area", "--fault", "6:1.0:0.15", "--t-end", "3",
                            "--csv", str(csv)])
    assert r.exit_code == 0, r.output
    assert (pd.read_csv(csv)["in_synchronism"] == 1).all()
