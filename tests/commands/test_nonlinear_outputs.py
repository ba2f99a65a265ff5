"""What qcar simulate writes for a nonlinear car, its bad input, and the shipped synthetic damper.

Checked against what the code did not write: numpy.interp of the damper table, the issue's
closed forms (asin of the deflection over the arm length, the stop's spring law), the independent
reference integrator of tests/models/test_nonlinear.py for the counts.
"""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import nonlinear_reference
from qcar.models import SEAT3

REF = nonlinear_reference()
ROOT = Path(__file__).resolve().parents[2]
SYNTHETIC = ROOT / "studies" / "curves" / "synthetic_damper.csv"
ROAD = ["--road", "bump:h=0.02,l=0.5", "--speed", "40", "--duration", "1", "--lead-in", "0.1"]
BASE = ["mp", "ms", "mu", "b1", "b2", "k1", "k2", "kt", "bt"]
LINEAR_COLUMNS = ["t", "road", "seat_disp", "seat_vel", "seat_acc", "seat_wacc", "body_disp", "body_vel",
                  "body_acc", "body_wacc", "wheel_disp", "wheel_vel", "wheel_acc", "seat_defl", "susp_defl",
                  "tire_defl", "tire_force"]


def _sets(P):
    return [a for k, v in P.items() for a in ("--set", f"{k}={v}")]


def test_columns_and_sections_appear_only_with_their_element(cli, tmp_path):
    code, _, err = cli("simulate", *ROAD, "--out", tmp_path / "lin")
    assert code == 0, err
    assert list(pd.read_csv(tmp_path / "lin" / "timeseries.csv").columns) == LINEAR_COLUMNS
    lin = json.loads((tmp_path / "lin" / "metrics.json").read_text())
    assert not {"stops", "arm"} & set(lin) and "lift_offs" not in lin["tire"]
    assert not (tmp_path / "lin" / "damper_curve.png").exists()

    code, _, err = cli("simulate", *ROAD, "--set", "b2_rebound=3000", "--out", tmp_path / "dual")
    assert code == 0, err
    cols = list(pd.read_csv(tmp_path / "dual" / "timeseries.csv").columns)
    assert cols == LINEAR_COLUMNS + ["damper_force", "spring_force", "stop_force", "tire_contact"]
    doc = json.loads((tmp_path / "dual" / "metrics.json").read_text())
    assert not {"stops", "arm", "stationary"} & set(doc) and "lift_offs" not in doc["tire"]
    assert (tmp_path / "dual" / "damper_curve.png").stat().st_size > 10_000

    code, _, err = cli("simulate", *ROAD, *_sets({**REF.STOPS, "arm_length": 0.35}),
                       "--out", tmp_path / "arm")
    assert code == 0, err
    cols = list(pd.read_csv(tmp_path / "arm" / "timeseries.csv").columns)
    assert cols[-3:] == ["arm_angle", "arm_rate", "arm_acc"]
    doc = json.loads((tmp_path / "arm" / "metrics.json").read_text())
    assert set(doc["stops"]) == {"hits", "time_s"}
    assert set(doc["arm"]) == {"angle_max", "angle_rms", "rate_max", "rate_rms", "acc_max", "acc_rms"}
    assert not (tmp_path / "arm" / "damper_curve.png").exists()  # a linear damper has no curve to show


def test_signals_follow_the_closed_forms(cli, tmp_path):
    P = {**REF.STOPS, "b2_rebound": 3000.0, "arm_length": 0.35}
    code, _, err = cli("simulate", *ROAD, *_sets(P), "--out", tmp_path / "r")
    assert code == 0, err
    ts = pd.read_csv(tmp_path / "r" / "timeseries.csv")
    d, v = ts["susp_defl"].to_numpy(), (ts["body_vel"] - ts["wheel_vel"]).to_numpy()
    L = P["arm_length"]
    np.testing.assert_allclose(ts["arm_angle"], np.arcsin(d / L), rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(ts["arm_rate"], v / np.sqrt(L ** 2 - d ** 2), rtol=1e-8, atol=1e-12)
    stop = np.where(d > 0.01, 2e5 * (d - 0.01), np.where(d < -0.01, 2e5 * (d + 0.01), 0.0))
    np.testing.assert_allclose(ts["stop_force"], stop, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(ts["spring_force"], SEAT3.nominal["k2"] * d, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ts["damper_force"], np.where(v > 0, 3000.0, 1550.0) * v, rtol=1e-8, atol=1e-9)
    assert (ts["tire_contact"] == 1).all()
    assert np.abs(stop).max() > 100.0  # the stop acted


def test_lift_off_counts_against_the_reference(cli, tmp_path):
    P = {**REF.LIFT}
    road = ["--road", "bump:h=0.05,l=0.5", *ROAD[2:]]
    code, out, err = cli("simulate", *road, *_sets(P), "--out", tmp_path / "r")
    assert code == 0, err
    assert "lifts off" not in err  # modelled: no validity warning
    doc = json.loads((tmp_path / "r" / "metrics.json").read_text())
    ts = pd.read_csv(tmp_path / "r" / "timeseries.csv")
    sc = REF._scenario(0.05)
    ref, W = REF.reference(SEAT3, P, sc)
    contact = ref["tire_contact"]
    rises = int(np.sum((contact[1:] == 0) & (contact[:-1] == 1)))
    assert doc["tire"]["lift_offs"] == rises >= 1
    # airborne time: the sampled record's count of airborne samples, within a sample per lift-off
    assert abs(doc["tire"]["airborne_s"] - sc.dt * np.sum(contact == 0)) <= sc.dt * (rises + 1)
    assert np.array_equal(ts["tire_contact"].to_numpy(), contact)
    assert ts["tire_force"].max() <= W * (1 + 1e-9)  # capped at the static load


def test_arm_beyond_its_reach_is_exit_1_naming_arm_angle(cli, tmp_path):
    code, _, err = cli("simulate", "--road", "bump:h=0.05,l=0.5", "--duration", "1",
                       "--set", "arm_length=0.021", "--out", tmp_path / "r")
    assert code == 1 and "arm_angle" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


BAD = {
    "non-monotone": (["velocity,force", "-1,-100", "0,50", "1,30"], [], "monotone"),
    "not through the offset": (["velocity,force", "-1,-100", "0,50", "1,300"], [], "pass through"),
    "offset elsewhere": (["velocity,force", "-1,-100", "0,50", "1,300"], ["curve_offset=20"], "pass through"),
    "empty": ([], [], "empty"),
    "header only": (["velocity,force"], [], "at least two"),
    "no header": (["-1,-100", "1,300"], [], "header"),
    "not numeric": (["velocity,force", "-1,-100", "0,x", "1,300"], [], "not a number"),
    "nan": (["velocity,force", "-1,-100", "0,nan", "1,300"], [], "finite"),
    "three columns": (["velocity,force", "-1,-100,3", "1,300,3"], [], "two values"),
    "b2 with a curve": (["velocity,force", "-1,-100", "0,0", "1,300"], ["b2=2000"], "b2"),
    "b2_rebound with a curve": (["velocity,force", "-1,-100", "0,0", "1,300"], ["b2_rebound=2000"],
                                "b2_rebound"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_curves_are_one_line_exit_2_nothing_written(cli, tmp_path, case):
    lines, sets, word = BAD[case]
    csv = tmp_path / "c.csv"
    csv.write_text("".join(f"{x}\n" for x in lines))
    code, _, err = cli("simulate", "--damper-curve", csv, *[a for s in sets for a in ("--set", s)],
                       "--out", tmp_path / "r")
    assert code == 2 and len(err.strip().splitlines()) == 1 and word in err, err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("sets, word", [
    (["stop_gap_rebound=-0.01", "stop_k=1e5"], "stop_gap_rebound"),
    (["stop_gap_compression=0.02"], "stop_k"),
    (["tire_lift_off=2"], "tire_lift_off"),
    (["tire_lift_off=0.5"], "tire_lift_off"),
    (["arm_length=0.04", "rattle_space=0.05"], "rattle_space"),
    (["arm_length=0.05", "rattle_space=0.05"], "rattle_space"),
    (["arm_length=0.03", "stop_gap_compression=0.05", "stop_k=1e5"], "stop_gap_compression"),
    (["arm_length=0", ], "arm_length"),
    (["curve_offset=10"], "damper_curve"),
    (["damper_curve=3"], "--damper-curve"),
])
def test_bad_elements_are_one_line_exit_2_nothing_written(cli, tmp_path, sets, word):
    code, _, err = cli("simulate", *[a for s in sets for a in ("--set", s)], "--out", tmp_path / "r")
    assert code == 2 and len(err.strip().splitlines()) == 1 and word in err, err
    assert not (tmp_path / "r").exists()


def test_missing_curve_file_is_exit_2(cli, tmp_path):
    code, _, err = cli("simulate", "--damper-curve", tmp_path / "none.csv", "--out", tmp_path / "r")
    assert code == 2 and "none.csv" in err and not (tmp_path / "r").exists()
    code, _, err = cli("simulate", "--damper-curve", tmp_path, "--out", tmp_path / "r")
    assert code == 2 and len(err.strip().splitlines()) == 1 and not (tmp_path / "r").exists()


def test_the_synthetic_damper_ships_and_the_force_is_its_table(cli, tmp_path):
    """The simulated damper force at every sample is numpy.interp of the table at the sample's
    relative velocity (linear extrapolation by hand beyond it); the table is rebound 3x compression."""
    tab = pd.read_csv(SYNTHETIC, comment="#")
    vs, fs = tab["velocity"].to_numpy(float), tab["force"].to_numpy(float)
    assert np.all(np.diff(vs) > 0) and np.all(np.diff(fs) > 0) and np.interp(0.0, vs, fs) == 0.0
    pos = vs > 0
    np.testing.assert_allclose(fs[pos], -3.0 * np.interp(-vs[pos], vs, fs), rtol=1e-12)
    assert "synthetic" in SYNTHETIC.read_text().lower()
    code, _, err = cli("simulate", *ROAD, "--damper-curve", SYNTHETIC, "--set", "curve_rebound_scale=1.1",
                       "--out", tmp_path / "r")
    assert code == 0, err
    ts = pd.read_csv(tmp_path / "r" / "timeseries.csv")
    v = (ts["body_vel"] - ts["wheel_vel"]).to_numpy()
    expect = np.interp(v, vs, fs)
    lo, hi = v < vs[0], v > vs[-1]
    expect[lo] = fs[0] + (fs[1] - fs[0]) / (vs[1] - vs[0]) * (v[lo] - vs[0])
    expect[hi] = fs[-1] + (fs[-1] - fs[-2]) / (vs[-1] - vs[-2]) * (v[hi] - vs[-1])
    expect *= np.where(v > 0, 1.1, 1.0)
    np.testing.assert_allclose(ts["damper_force"], expect, rtol=1e-8, atol=1e-6)
    assert np.ptp(v) > 0.3  # the run crossed several breakpoints
    assert (tmp_path / "r" / "damper_curve.png").is_file()


def test_the_optimize_report_shows_the_elements_and_the_optimums_counts(cli, tmp_path):
    from qcar.models.parameters import NONLINEAR_UNITS

    out = tmp_path / "o"
    code, _, err = cli("optimize", "--design", "b2,k2", "--set", "stop_gap_compression=0.01",
                       "--set", "stop_k=1e5", "--set", "tire_lift_off=1", "--road", "bump:h=0.05,l=0.5",
                       "--duration", "1", "--lead-in", "0.5", "--method", "shooting", "--global", "off",
                       "--quiet", "--out", out)
    assert code == 0, err
    doc = json.loads((out / "optimum.json").read_text())
    md = (out / "report.md").read_text()
    section = md.split("## Nonlinear elements", 1)[1].split("\n## ", 1)[0]
    for name in ("stop_gap_compression", "stop_k", "tire_lift_off"):
        row = next(line for line in section.splitlines() if line.startswith(f"| {name} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert float(cells[1]) == pytest.approx(doc["vehicle"][name], rel=1e-4)
        assert cells[2] == NONLINEAR_UNITS[name]
    assert f"hit {doc['stops']['hits']} times" in section
    assert f"left the road {doc['tire']['lift_offs']} times" in section
    assert "<h2>Nonlinear elements</h2>" in (out / "report.html").read_text()


def test_the_report_shows_a_damper_table_by_its_range():
    from qcar.optimizer.outputs.runreport import element_blocks

    blocks = element_blocks({"b2": 1.0, "damper_curve": [[-1.0, -300.0], [0.0, 0.0], [2.0, 900.0]],
                             "curve_rebound_scale": 1.5}, {})
    rows = {r[0]: r for r in blocks[1].rows}
    assert rows["damper_curve"][1].startswith("3 points, -1 to 2 m/s, -300 to 900 N")
    assert rows["curve_rebound_scale"][1] == "1.5"
    assert element_blocks({"b2": 1.0, "k2": 2.0}, {}) == []
