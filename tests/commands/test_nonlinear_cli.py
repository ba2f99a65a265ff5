"""The nonlinear elements through the command line and the TOML files: --set, --damper-curve,
design.toml (with [damper] curve), a study's [parameters], qcar model.

Every simulated result is checked against the independent reference of
tests/models/test_nonlinear.py (LSODA at rtol 1e-11 on the same first-order-hold road, the element
laws written from the issue's equations), read back from the files the command wrote.
"""
import json

import numpy as np
import pandas as pd
import pytest
from conftest import nonlinear_reference
from qcar.models import QC2, SEAT3, Scenario
from qcar.models.parameters import NONLINEAR_UNITS

REF = nonlinear_reference()
ROAD = ["--road", "bump:h=0.02,l=0.5", "--speed", "40", "--duration", "1", "--lead-in", "0.1"]
TOL = 2e-6  # the reference's 1e-6 and the CSV's 10 significant digits


def _scenario(h=0.02):
    return Scenario(road=f"bump:h={h},l=0.5", speed_kmh=40.0, duration_s=1.0, lead_in_s=0.1, dt=0.001)


def _sets(P):
    return [a for k, v in P.items() for a in ("--set", f"{k}={v}")]


def _write_curve(path, table, header="velocity,force"):
    path.write_text(header + "\n" + "".join(f"{v!r},{f!r}\n" for v, f in table))
    return path


def _check_against_reference(folder, model, P, h=0.02, names=("seat_acc", "body_acc", "wheel_acc",
                                                              "susp_defl", "tire_force")):
    ts = pd.read_csv(folder / "timeseries.csv")
    ref, _ = REF.reference(model, P, _scenario(h))
    for name in names:
        if model is QC2 and name == "seat_acc":
            continue
        for fn in (lambda a: np.abs(a).max(), lambda a: np.sqrt(np.mean(a ** 2))):
            a, b = fn(ts[name].to_numpy()), fn(ref[name])
            assert abs(a - b) <= TOL * b, (name, a, b)


def test_set_takes_the_dual_rate_dampers_stops_and_arm(cli, tmp_path):
    P = {**REF.DUAL, **REF.STOPS, "arm_length": 0.35}
    code, out, err = cli("simulate", *ROAD, *_sets(P), "--out", tmp_path / "r")
    assert code == 0, err
    _check_against_reference(tmp_path / "r", SEAT3, P)
    doc = json.loads((tmp_path / "r" / "metrics.json").read_text())
    for k, v in P.items():
        assert doc["parameters"][k] == pytest.approx(v, rel=1e-15)
    assert "stationary" not in doc  # no Gaussian stationary response of a nonlinear car


def test_qc2_takes_its_elements_but_not_a_seat_damper(cli, tmp_path):
    P = {**REF.STOPS, "b2": 1000.0, "b2_rebound": 3000.0}
    code, _, err = cli("simulate", "--model", "qc2", *ROAD, *_sets(P), "--out", tmp_path / "r")
    assert code == 0, err
    _check_against_reference(tmp_path / "r", QC2, P)
    code, _, err = cli("simulate", "--model", "qc2", "--set", "b1_rebound=900", "--out", tmp_path / "x")
    assert code == 2 and "b1_rebound" in err and not (tmp_path / "x").exists()


def test_damper_curve_file_replaces_b2(cli, tmp_path):
    table = REF.CURVE["damper_curve"]
    csv = _write_curve(tmp_path / "dyno.csv", table)
    scal = {k: REF.CURVE[k] for k in ("curve_offset", "curve_rebound_scale", "curve_compression_scale")}
    code, _, err = cli("simulate", *ROAD, "--damper-curve", csv, *_sets(scal), "--out", tmp_path / "r")
    assert code == 0, err
    _check_against_reference(tmp_path / "r", SEAT3, REF.CURVE)
    rec = json.loads((tmp_path / "r" / "metrics.json").read_text())["parameters"]
    assert rec["damper_curve"] == [list(map(float, p)) for p in table]
    assert "b2" not in rec  # the table replaces b2 v: no value that means nothing is recorded


def test_design_file_with_a_damper_curve_relative_to_it(cli, tmp_path, monkeypatch):
    sub = tmp_path / "cars"
    sub.mkdir()
    _write_curve(sub / "dyno.csv", REF.CURVE["damper_curve"])
    (sub / "design.toml").write_text(
        'model = "seat3"\n[parameters]\ncurve_offset = 150.0\ncurve_rebound_scale = 1.2\n'
        'curve_compression_scale = 0.9\nstop_gap_compression = 0.01\nstop_gap_rebound = 0.01\n'
        'stop_k = 2e5\n[damper]\ncurve = "dyno.csv"\n')
    monkeypatch.chdir(tmp_path)  # the curve is found beside the design file, not in the working folder
    code, _, err = cli("simulate", *ROAD, "--design", "cars/design.toml", "--out", "r")
    assert code == 0, err
    _check_against_reference(tmp_path / "r", SEAT3, {**REF.CURVE, **REF.STOPS})


def test_design_file_round_trips_the_nonlinear_car(cli, tmp_path):
    from qcar.optimizer.formulation import designfile

    P = {**SEAT3.nominal, **REF.DUAL, **REF.STOPS, "tire_lift_off": 1.0, "arm_length": 0.4}
    (tmp_path / "d.toml").write_text(designfile.text("seat3", P))
    assert designfile.read(tmp_path / "d.toml") == ("seat3", P)
    table = {**SEAT3.nominal, **REF.CURVE}
    (tmp_path / "c.toml").write_text(designfile.text("seat3", table))
    name, back = designfile.read(tmp_path / "c.toml")
    assert "b2" not in back
    assert [list(p) for p in back["damper_curve"]] == [list(p) for p in table["damper_curve"]]


def test_overwrite_never_deletes_the_curve_file(cli, tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    csv = _write_curve(out / "dyno.csv", REF.CURVE["damper_curve"])
    (out / "old.txt").write_text("earlier result")
    code, _, err = cli("simulate", "--damper-curve", csv, "--set", "curve_offset=150", "--out", out,
                       "--overwrite")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert csv.is_file() and (out / "old.txt").is_file()


def test_config_reads_the_curve_relative_to_itself(tmp_path, monkeypatch):
    from qcar.optimizer.formulation.config import load

    (tmp_path / "a").mkdir()
    _write_curve(tmp_path / "a" / "dyno.csv", REF.CURVE["damper_curve"])
    (tmp_path / "a" / "opt.toml").write_text(
        '[parameters]\ncurve_offset = 150.0\n[damper]\ncurve = "dyno.csv"\n')
    monkeypatch.chdir(tmp_path)
    cfg = load("a/opt.toml")
    vs, fs = cfg["parameters"]["damper_curve"]
    assert list(zip(vs, fs)) == [tuple(map(float, p)) for p in REF.CURVE["damper_curve"]]
    assert cfg["parameters"]["curve_offset"] == 150.0


def test_study_parameters_and_vary_take_the_elements(cli, tmp_path):
    (tmp_path / "s.toml").write_text(
        'kind = "variation"\n[scenario]\nroad = "bump:h=0.02,l=0.5"\nduration_s = 1.0\nlead_in_s = 0.1\n'
        '[parameters]\nb2 = 1000.0\nstop_gap_compression = 0.01\nstop_gap_rebound = 0.01\nstop_k = 2e5\n'
        '[[vary]]\nname = "b2_rebound"\nvalues = [2000.0, 3000.0]\n')
    code, _, err = cli("study", tmp_path / "s.toml", "--out", tmp_path / "r")
    assert code == 0, err
    rows = pd.read_csv(tmp_path / "r" / "cases.csv")
    assert list(rows["b2_rebound"]) == [1000.0, 2000.0, 3000.0]  # the base case: rebound = compression
    for _, row in rows.iterrows():
        P = {**REF.STOPS, "b2": 1000.0, "b2_rebound": row["b2_rebound"]}
        ref, _ = REF.reference(SEAT3, P, _scenario())
        for col, sig in (("seat_acc_max", "seat_acc"), ("suspension_defl_max", "susp_defl")):
            b = np.abs(ref[sig]).max()
            assert abs(row[col] - b) <= TOL * b, (col, row[col], b)


def test_model_lists_every_element_and_labels_the_linearised_modes(cli):
    code, out, _ = cli("model")
    assert code == 0
    for name, unit in NONLINEAR_UNITS.items():
        line = next(s for s in out.splitlines() if s.split()[:1] == [name])
        assert f" {unit} " in line
    assert "linearised" not in out
    code, out_nl, _ = cli("model", "--set", "b2_rebound=4000", "--set", "stop_gap_rebound=0.05",
                          "--set", "stop_k=1e5")
    assert code == 0 and "linearised" in out_nl and "compression rates" in out_nl
    modes = [s for s in out.splitlines() if " Hz " in s]
    assert modes == [s for s in out_nl.splitlines() if " Hz " in s]  # the compression rate is b2


def test_model_of_a_curve_car_uses_the_tables_compression_slope(cli, tmp_path):
    table = REF.CURVE["damper_curve"]
    csv = _write_curve(tmp_path / "dyno.csv", table)
    code, out, err = cli("model", "--damper-curve", csv, "--set", "curve_offset=150",
                         "--set", "curve_compression_scale=0.9")
    assert code == 0, err
    slope = (150.0 - 0.0) / 0.05 * 0.9  # the segment (-0.05, 0) to (0, 150), by hand
    code, lin, _ = cli("model", "--set", f"b2={slope!r}")
    assert [s for s in out.splitlines() if " Hz " in s] == [s for s in lin.splitlines() if " Hz " in s]


def test_toml_files_with_a_bad_or_missing_curve_are_exit_2_before_any_work(cli, tmp_path):
    (tmp_path / "bad.csv").write_text("velocity,force\n-1,-100\n0,50\n1,30\n")
    (tmp_path / "opt.toml").write_text('[damper]\ncurve = "bad.csv"\n')
    code, _, err = cli("optimize", "--config", tmp_path / "opt.toml", "--duration", "0.5",
                       "--out", tmp_path / "o")
    assert code == 2 and "monotone" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "s.toml").write_text('kind = "variation"\n[damper]\ncurve = "missing.csv"\n'
                                     '[[vary]]\nname = "curve_rebound_scale"\nvalues = [1.5]\n')
    code, _, err = cli("study", tmp_path / "s.toml", "--out", tmp_path / "s")
    assert code == 2 and "missing.csv" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "d.toml").write_text('model = "seat3"\n[parameters]\nk2 = 2e4\n[damper]\ncurve = "bad.csv"\n'
                                     'extra = 1\n')
    code, _, err = cli("simulate", "--design", tmp_path / "d.toml", "--out", tmp_path / "d")
    assert code == 2 and "extra" in err
    assert not any((tmp_path / n).exists() for n in ("o", "s", "d"))


def test_a_study_on_the_synthetic_curve_overwrites_never_its_curve(cli, tmp_path):
    import shutil
    from pathlib import Path

    shipped = Path(__file__).resolve().parents[2] / "studies" / "curves" / "synthetic_damper.csv"
    out = tmp_path / "r"
    out.mkdir()
    shutil.copy(shipped, out / "dyno.csv")
    (out / "s.csv").write_text("x")
    (tmp_path / "s.toml").write_text('kind = "variation"\n[scenario]\nduration_s = 0.5\n'
                                     '[damper]\ncurve = "r/dyno.csv"\n'
                                     '[[vary]]\nname = "curve_rebound_scale"\nvalues = [1.5]\n')
    code, _, err = cli("study", tmp_path / "s.toml", "--out", out, "--overwrite")
    assert code == 2 and "damper curve" in err and (out / "dyno.csv").is_file()


def test_the_study_report_shows_the_elements_of_its_car(cli, tmp_path):
    (tmp_path / "s.toml").write_text(
        'kind = "variation"\n[scenario]\nduration_s = 0.5\nlead_in_s = 0.1\n'
        '[parameters]\nstop_gap_rebound = 0.03\nstop_k = 2e5\n[[vary]]\nname = "b2"\nvalues = [1200.0]\n')
    code, _, err = cli("study", tmp_path / "s.toml", "--out", tmp_path / "r", "--quiet")
    assert code == 0, err
    md = (tmp_path / "r" / "report.md").read_text()
    assert "## Nonlinear elements" in md
    assert "| stop_gap_rebound | 0.03 | m |" in md and "| stop_k | 200000 | N/m |" in md


@pytest.mark.parametrize("mu", ["1e-300", "1e-3"])
def test_an_unresolvable_fastest_mode_is_exit_2_not_a_hang(tmp_path, mu):
    """An absurd unsprung mass puts the wheel-hop mode far beyond what the nonlinear stepper can
    resolve at dt (its stiff-region sub-steps once halved forever): one line on stderr naming the
    fastest mode and dt, exit 2, nothing written, within seconds (its own process, a timeout)."""
    from conftest import qcar

    out = tmp_path / "sim"
    r = qcar("simulate", "--set", "b2_rebound=3000", "--set", f"mu={mu}", "--duration", "1",
             "--out", out, timeout=60)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "fastest mode" in r.stderr and "dt" in r.stderr
    assert "Traceback" not in r.stderr and not out.exists()


def test_a_light_but_plausible_wheel_still_simulates(cli, tmp_path):
    """The check refuses only what the stepper cannot resolve: a 5 kg wheel runs."""
    code, _, err = cli("simulate", "--set", "b2_rebound=3000", "--set", "mu=5", "--duration", "1",
                       "--out", tmp_path / "sim")
    assert code == 0, err


def test_no_column_of_a_nonlinear_car_prints_negative_zero(cli, tmp_path):
    """An idle element's force is a product with a zero factor (a stop not engaged: its gap times
    0), -0.0 when the other factor is negative; the files say 0, never -0."""
    import re
    from pathlib import Path

    curve = Path(__file__).resolve().parents[2] / "studies" / "curves" / "synthetic_damper.csv"
    out = tmp_path / "sim"
    code, _, err = cli("simulate", "--set", "arm_length=0.4", "--damper-curve", curve,
                       "--duration", "1", "--out", out)
    assert code == 0, err
    rows = (out / "timeseries.csv").read_text().splitlines()
    header = rows[0].split(",")
    negative_zero = {header[j] for r in rows[1:] for j, f in enumerate(r.split(",")) if f == "-0"}
    assert negative_zero == set(), sorted(negative_zero)
    first = dict(zip(header, rows[1].split(",")))
    assert float(first["t"]) == 0.0 and first["stop_force"] == "0"
    assert not re.search(r"-0\.0(?![0-9e])", (out / "metrics.json").read_text())
