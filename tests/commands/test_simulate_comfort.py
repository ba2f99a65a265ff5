"""``qcar simulate`` and ``qcar comfort``: happy paths checked against the
road definitions and ISO 2631-1 Table 3, error paths checked for the contract
(exit status 2, one line on stderr, no traceback, nothing written).

Most runs call the console entry point in-process (fast); a few go through a
real subprocess so the exit status is the process's own.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from conftest import run_cli

V = 40 / 3.6


@pytest.fixture(autouse=True)
def _no_debug(monkeypatch):
    monkeypatch.delenv("QCAR_DEBUG", raising=False)


qcar = run_cli  # qcar(capsys, *args) -> (exit status, stdout, stderr)


def simulate_ok(capsys, out, *args):
    code, stdout, err = qcar(capsys, "simulate", "--out", out, *args)
    assert code == 0, err
    ts = pd.read_csv(out / "timeseries.csv")
    doc = json.loads((out / "metrics.json").read_text())
    for png in ("road_profile.png", "seat_displacement.png", "seat_response.png", "tire_deflection.png"):
        assert (out / png).stat().st_size > 1000, png
    assert "wrote" in stdout
    return ts, doc


def test_simulate_bump(tmp_path, capsys):
    ts, doc = simulate_ok(capsys, tmp_path / "o", "--road", "bump:h=0.05,l=0.5", "--duration", "2")
    assert ts["t"].iloc[0] == 0.0 and ts["t"].iloc[-1] == pytest.approx(2.0)
    assert ts["road"].max() == pytest.approx(0.05, abs=1e-4)
    # the bump lasts l / V seconds
    on = ts["t"][ts["road"] > 0]
    assert on.max() - on.min() == pytest.approx(0.5 / V, abs=2e-3)
    assert "stationary" not in doc
    assert doc["model"] == "seat3"
    assert doc["tire"]["load_ratio_max"] == pytest.approx(
        doc["tire"]["load_max"] / (448 * 9.80665), rel=1e-9)
    assert doc["seat"]["acc_max"] == pytest.approx(ts["seat_acc"].abs().max(), rel=1e-6)


def test_simulate_step_and_sine(tmp_path, capsys):
    ts, _ = simulate_ok(capsys, tmp_path / "s", "--road", "step:h=0.03", "--duration", "8")
    assert np.all(ts["road"] == 0.03)  # step at x = 0 = t = 0
    assert ts["body_disp"].iloc[-1] == pytest.approx(0.03, abs=1e-4)
    ts, doc = simulate_ok(capsys, tmp_path / "w", "--road", "sine:a=0.01,wl=5", "--duration", "3")
    assert np.allclose(ts["road"], 0.01 * np.sin(2 * math.pi * V * ts["t"] / 5), atol=1e-9)
    assert doc["scenario"]["road"] == "sine:a=0.01,wl=5"


def test_simulate_csv_road(tmp_path, capsys):
    x = np.linspace(100.0, 130.0, 301)
    z = 0.02 * np.sin(x) * np.exp(-((x - 110) / 5) ** 2)
    prof = tmp_path / "in" / "road.csv"
    prof.parent.mkdir()
    pd.DataFrame({"x": x, "z": z}).to_csv(prof, index=False)
    ts, _ = simulate_ok(capsys, tmp_path / "o", "--road", f"csv:{prof}", "--duration", "2")
    # the car starts at the first x
    assert np.allclose(ts["road"], np.interp(x[0] + V * ts["t"], x, z), atol=1e-12)


def test_simulate_iso8608_and_qc2(tmp_path, capsys):
    ts, doc = simulate_ok(capsys, tmp_path / "q", "--road", "iso8608:D", "--model", "qc2",
                          "--duration", "2", "--set", "b2=2000")
    assert doc["model"] == "qc2" and doc["parameters"]["b2"] == 2000.0
    assert "mp" not in doc["parameters"]
    assert np.all(ts["seat_defl"] == 0.0)
    assert np.array_equal(ts["seat_disp"], ts["body_disp"])
    assert np.allclose(ts["susp_defl"], ts["body_disp"] - ts["wheel_disp"], atol=1e-9)
    assert np.allclose(ts["tire_defl"], ts["wheel_disp"] - ts["road"], atol=1e-9)
    assert np.allclose(ts["tire_force"], 190000.0 * ts["tire_defl"], rtol=1e-6, atol=1e-6)
    assert set(doc["stationary"]) >= {"seat_wrms", "seat_acc_rms", "seat_defl_rms",
                                      "susp_defl_rms", "tire_load_rms"}


def test_simulate_is_deterministic(tmp_path, capsys):
    args = ("--road", "iso8608:C", "--seed", "9", "--duration", "1.5")
    simulate_ok(capsys, tmp_path / "a", *args)
    simulate_ok(capsys, tmp_path / "b", *args)
    for name in ("timeseries.csv", "metrics.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    simulate_ok(capsys, tmp_path / "c", "--road", "iso8608:C", "--seed", "10", "--duration", "1.5")
    other = (tmp_path / "c" / "timeseries.csv").read_bytes()
    assert (tmp_path / "a" / "timeseries.csv").read_bytes() != other


def sine_csv(path, amp, f, columns=None, duration=30.0, dt=0.001):
    t = np.arange(0.0, duration + dt / 2, dt)
    cols = {"t": t}
    cols.update(columns or {"acc": amp * np.sin(2 * math.pi * f * t)})
    pd.DataFrame(cols).to_csv(path, index=False, float_format="%.12g")
    return path


# ISO 2631-1 Table 3 weighting factors (independent of the code)
@pytest.mark.parametrize("weighting,f,factor", [("wk", 4.0, 0.967), ("wk", 1.0, 0.482),
                                                ("wk", 12.5, 0.902), ("wd", 2.0, 0.890)])
def test_comfort_of_a_sine_is_amplitude_over_root_two_times_table3(tmp_path, capsys, weighting, f, factor):
    amp = 0.8
    path = sine_csv(tmp_path / "acc.csv", amp, f)
    code, out, err = qcar(capsys, "comfort", path, "--weighting", weighting, "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["weighting"] == weighting and res["column"] == "acc"
    assert res["dt"] == pytest.approx(0.001)
    assert res["wrms"] == pytest.approx(amp / math.sqrt(2) * factor, rel=0.01)
    assert res["unweighted_rms"] == pytest.approx(amp / math.sqrt(2), rel=1e-4)
    assert res["crest_factor"] < 2.0 and "note" not in res


def test_comfort_column_option_and_text_output(tmp_path, capsys):
    t = np.arange(0.0, 20.0005, 0.001)
    path = sine_csv(tmp_path / "two.csv", 0, 0, columns={
        "lateral": 0.1 * np.sin(2 * math.pi * 1.0 * t),
        "vertical": 2.0 * np.sin(2 * math.pi * 5.0 * t)}, duration=20.0)
    code, out, err = qcar(capsys, "comfort", path, "--json")
    assert code == 2 and "--column" in err and "lateral, vertical" in err  # neither says acceleration
    code, out, _ = qcar(capsys, "comfort", path, "--column", "vertical", "--json")
    res = json.loads(out)
    assert res["column"] == "vertical"
    assert res["wrms"] == pytest.approx(2.0 / math.sqrt(2) * 1.039, rel=0.01)
    # Annex C: a_w = 1.47 lies above sqrt(1.25 * 1.6)
    assert res["comfort"] == "very uncomfortable"
    code, out, _ = qcar(capsys, "comfort", path, "--column", "vertical")
    assert code == 0
    assert "very uncomfortable" in out and "wrms" in out and "column vertical" in out


def test_comfort_of_qcar_timeseries_uses_seat_acc(tmp_path, capsys):
    """On qcar's own timeseries.csv the record is seat_acc (not the road height, the first column),
    and a_w equals the simulator's own seat a_w."""
    simulate_ok(capsys, tmp_path / "s", "--duration", "4")
    code, out, err = qcar(capsys, "comfort", tmp_path / "s" / "timeseries.csv", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["column"] == "seat_acc" and "column seat_acc" in err
    metrics = json.loads((tmp_path / "s" / "metrics.json").read_text())
    # the record starts at t = 0 without the simulator's lead-in, so a_w differs a little
    assert res["wrms"] == pytest.approx(metrics["seat"]["wrms"], rel=0.05)


@pytest.mark.parametrize("cols,chosen", [(["z", "az"], "az"), (["road", "body_acc"], "body_acc"),
                                         (["Accel_Z", "speed"], "Accel_Z")])
def test_comfort_picks_the_one_acceleration_column(tmp_path, capsys, cols, chosen):
    t = np.arange(0.0, 5.0005, 0.001)
    path = sine_csv(tmp_path / "r.csv", 0, 0, columns={c: np.sin(2 * math.pi * (i + 1) * t)
                                                       for i, c in enumerate(cols)}, duration=5.0)
    code, out, err = qcar(capsys, "comfort", path)
    assert code == 0, err
    assert f"column {chosen}," in out


def test_comfort_warns_when_the_band_is_above_nyquist(tmp_path, capsys):
    path = sine_csv(tmp_path / "slow.csv", 1.0, 1.0, dt=0.01, duration=20.0)
    code, out, err = qcar(capsys, "comfort", path, "--json")
    assert code == 0
    assert "warning" in err and "Nyquist" in err
    res = json.loads(out)
    assert "Nyquist" in res["sampling_note"]
    # in the warnings list, like every other command's: 100 Hz sampled, 2 x 89.8 Hz needed
    (w,) = [w for w in res["warnings"] if w["code"] == "weighting_aliasing"]
    assert w["value"] == pytest.approx(100.0) and w["limit"] == pytest.approx(2 * 80 * 10 ** 0.05)
    assert "Nyquist" in w["message"]


def shock_csv(path, at_s, duration=10.0, dt=0.001):
    """A 20 m/s^2 half-sine shock of 50 ms at ``at_s`` (s) in a quiet record, column az."""
    t = np.arange(0.0, duration + dt / 2, dt)
    a = np.where((t >= at_s) & (t < at_s + 0.05), 20.0 * np.sin(math.pi * (t - at_s) / 0.05), 0.0)
    pd.DataFrame({"t": t, "az": a}).to_csv(path, index=False, float_format="%.12g")
    return path


def test_comfort_counts_a_shock_in_the_first_seconds(tmp_path, capsys):
    """MTVV and crest factor from t = 0: a shock at 1 s scores as one at 6 s (within 1%), with no
    start-up warning (the record is quiet before it)."""
    res = []
    for at in (1.0, 6.0):
        code, out, err = qcar(capsys, "comfort", shock_csv(tmp_path / f"s{at:g}.csv", at), "--json")
        assert code == 0, err
        res.append(json.loads(out))
        assert res[-1]["warnings"] == [] and "warning" not in err
    early, late = res
    assert early["mtvv"] == pytest.approx(late["mtvv"], rel=0.01)
    assert early["crest_factor"] == pytest.approx(late["crest_factor"], rel=0.01)
    assert early["crest_factor"] > 9 and "VDV" in early["note"]


def test_comfort_rescores_the_bump_as_simulate_does(tmp_path, capsys):
    """qcar's bump timeseries.csv scored again: the car waits settled before the bump, so the
    simulator's filter (started at rest 5 s earlier) and qcar comfort's (at rest at t = 0) see the
    same record. They differ by the CSV's 10 significant digits and the weighting's zero padding
    (wrap-round below PAD_DECAY = 1e-6 of the response): 1e-6 relative."""
    out = tmp_path / "b"
    simulate_ok(capsys, out, "--road", "bump:h=0.05,l=0.5", "--duration", "2")
    seat = json.loads((out / "metrics.json").read_text())["seat"]
    code, stdout, err = qcar(capsys, "comfort", out / "timeseries.csv", "--json")
    assert code == 0, err
    res = json.loads(stdout)
    assert seat["mtvv"] > 0.3  # the bump's jolt, not a settled tail
    for key in ("mtvv", "crest_factor", "wrms", "vdv"):
        assert res[key] == pytest.approx(seat[key], rel=1e-6), key
    assert not [w for w in res["warnings"] if w["code"] == "weighting_start_up"]


def test_simulate_reads_mtvv_from_t0_whatever_the_lead_in(tmp_path, capsys):
    """On a bump the car waits settled before x = 0, so the lead-in changes nothing: with
    --lead-in 1 the MTVV and crest factor are the 5 s lead-in's (qcar skipped the 1.6 s of the
    weighting's settling time the lead-in had not covered, and so missed the bump at t = 0)."""
    docs = []
    for lead in ("1", "5"):
        simulate_ok(capsys, tmp_path / lead, "--road", "bump:h=0.05,l=0.5", "--duration", "4",
                    "--lead-in", lead)
        docs.append(json.loads((tmp_path / lead / "metrics.json").read_text())["seat"])
    for key in ("mtvv", "crest_factor"):
        assert docs[0][key] == pytest.approx(docs[1][key], rel=1e-6), key


def record_text(header, sep=",", dt=0.001, duration=10.0, f=4.0, amp=0.8):
    t = np.arange(0.0, duration + dt / 2, dt)
    a = amp * np.sin(2 * math.pi * f * t)
    return sep.join(header) + "\n" + "".join(f"{ti:.6f}{sep}{ai:.9f}\n" for ti, ai in zip(t, a))


@pytest.mark.parametrize("header,sep", [
    (["time", "az"], ","), (["time_s", "az"], ","), (["t_s", "az"], ","), (["Time", "az"], ","),
    (["TIME_S", "az"], ","), (["Time", "az"], ";"), (["time", "az"], "\t"), (["t", "az"], ";"),
])
def test_comfort_reads_the_usual_time_names_and_separators(tmp_path, capsys, header, sep):
    path = tmp_path / "r.csv"
    path.write_text(record_text(header, sep))
    code, out, err = qcar(capsys, "comfort", path, "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["column"] == "az" and res["dt"] == pytest.approx(0.001)
    # ISO 2631-1 Table 3: Wk(4 Hz) = 0.967; 10 s of a 4 Hz sine (its start-up: 0.4%)
    assert res["wrms"] == pytest.approx(0.8 / math.sqrt(2) * 0.967, rel=0.01)


@pytest.mark.parametrize("text", [
    "Time;az\n0,000;0,5\n0,001;0,6\n0,002;0,7\n",     # ';' fields, decimal comma
    "time\taz\n0,000\t0,5\n0,001\t0,6\n0,002\t0,7\n",  # tab fields, decimal comma
    "time,az\n0,000,0,5\n0,001,0,6\n0,002,0,7\n",     # ',' fields, decimal comma
])
def test_comfort_refuses_a_decimal_comma_and_says_so(tmp_path, capsys, text):
    path = tmp_path / "dc.csv"
    path.write_text(text)
    code, out, err = qcar(capsys, "comfort", path)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "decimal comma" in err or "decimals with a comma" in err


def test_comfort_with_two_time_columns_asks_for_time_column(tmp_path, capsys):
    t = np.arange(0.0, 3.0005, 0.001)
    path = tmp_path / "two.csv"
    # 'time' in ms, 't' in s: which is meant cannot be guessed
    pd.DataFrame({"time": 1e3 * t, "t": t, "az": np.sin(2 * math.pi * 4 * t)}).to_csv(path, index=False)
    code, out, err = qcar(capsys, "comfort", path)
    assert code == 2 and out == "" and "--time-column" in err and "time, t" in err
    assert len(err.strip().splitlines()) == 1
    code, out, err = qcar(capsys, "comfort", path, "--time-column", "t", "--json")
    assert code == 0, err
    assert json.loads(out)["dt"] == pytest.approx(0.001)


def test_time_column_picks_any_column(tmp_path, capsys):
    t = np.arange(0.0, 3.0005, 0.002)
    path = tmp_path / "stamp.csv"
    pd.DataFrame({"stamp": t, "az": np.sin(2 * math.pi * 4 * t)}).to_csv(path, index=False)
    code, _, err = qcar(capsys, "comfort", path)
    assert code == 2 and "no time column" in err and "--time-column" in err
    code, out, err = qcar(capsys, "comfort", path, "--time-column", "stamp", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["dt"] == pytest.approx(0.002) and res["duration"] == pytest.approx(3.0)


def test_comfort_checks_the_padded_size_before_weighting(tmp_path, capsys, monkeypatch):
    """3 rows 1e-9 s apart: the weighting's 7.8 s of zero padding would be 7.8e9 samples (58 GiB
    and more). Refused (exit 2, one line naming the sizes) before anything is weighted."""
    from qcar.models import weighting

    def no_weighting(*a, **k):
        raise AssertionError("weighted before the size check")

    monkeypatch.setattr(weighting, "apply", no_weighting)
    path = tmp_path / "ns.csv"
    path.write_text("t,az\n0,1\n1e-09,2\n2e-09,3\n")
    code, out, err = qcar(capsys, "comfort", path)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "padding" in err and "5,000,000" in err


def test_comfort_of_a_tiny_record_is_finite_and_scales(tmp_path, capsys):
    """A +-1e-320 record (subnormal: its squares underflow to 0, which gave crest factor inf with a
    comfort label). Its figures are the same record's at 1e320 times that size (made as 1e160 x
    1e160: 1e320 itself overflows) times 1e-320: the crest factor to 1e-9, the r.m.s. values to
    the subnormal spacing 4.9e-324."""
    t = np.arange(0.0, 5.0005, 0.001)
    sq = np.where(np.sin(2 * math.pi * 2.0 * t + 0.1) >= 0, 1.0, -1.0)
    tiny = sq * 1e-320
    big = tiny * 1e160 * 1e160
    res = {}
    for name, a in (("tiny", tiny), ("big", big)):
        path = tmp_path / f"{name}.csv"
        pd.DataFrame({"t": t, "az": a}).to_csv(path, index=False, float_format="%.17g")
        code, out, err = qcar(capsys, "comfort", path, "--json")
        assert code == 0, err
        assert "inf" not in out.lower() and "nan" not in out.lower()
        res[name] = json.loads(out)
    tiny_r, big_r = res["tiny"], res["big"]
    assert tiny_r["crest_factor"] == pytest.approx(big_r["crest_factor"], rel=1e-9)
    assert tiny_r["unweighted_rms"] == pytest.approx(abs(tiny[0]), rel=1e-12)
    for key in ("wrms", "vdv", "mtvv"):
        assert tiny_r[key] > 0
        assert tiny_r[key] == pytest.approx(big_r[key] * 1e-160 * 1e-160, rel=1e-9, abs=1e-323), key
    assert tiny_r["comfort"] == "not uncomfortable"


def bad_inputs(d):
    d.mkdir()
    t = np.arange(0, 2, 0.01)
    pd.DataFrame({"clock": t, "a": t}).to_csv(d / "not.csv", index=False)
    pd.DataFrame({"t": t}).to_csv(d / "only_t.csv", index=False)
    tt = t.copy()
    tt[50:] += 0.003
    pd.DataFrame({"t": tt, "a": t}).to_csv(d / "jitter.csv", index=False)
    a = np.sin(t)
    a[20] = np.nan
    pd.DataFrame({"t": t, "a": a}).to_csv(d / "nan.csv", index=False)
    pd.DataFrame({"t": t, "a": t}).to_csv(d / "good.csv", index=False)
    pd.DataFrame({"t": t, "z": t}).to_csv(d / "height.csv", index=False)
    pd.DataFrame({"d": t * 100, "z": t}).to_csv(d / "road_nox.csv", index=False)
    pd.DataFrame({"x": -t * 100, "z": t}).to_csv(d / "road_dec.csv", index=False)
    return d


COMFORT_ERRORS = [  # file, extra options, a word the message must contain
    ("not.csv", [], "no time column"), ("only_t.csv", [], "acceleration column"),
    ("jitter.csv", [], "not uniform"), ("nan.csv", [], "NaN"),
    ("good.csv", ["--column", "vertical"], "vertical"), ("missing.csv", [], "no such file"),
    ("good.csv", ["--weighting", "wz"], "wz"), ("height.csv", [], "--column"),
]


@pytest.mark.parametrize("name,extra,word", COMFORT_ERRORS)
def test_comfort_errors(tmp_path, capsys, name, extra, word):
    d = bad_inputs(tmp_path / "in")
    code, out, err = qcar(capsys, "comfort", d / name, *extra)
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and out == ""
    assert word in err


SIMULATE_ERRORS = [
    (["--road", "csv:{d}/road_nox.csv"], "column(s) x"),
    (["--road", "csv:{d}/road_dec.csv"], "increasing"),
    (["--road", "csv:{d}/nothere.csv"], "no such file"), (["--road", "iso8608:J"], "class 'J'"),
    (["--speed", "-40"], "speed"), (["--set", "mu=-45"], "mu"), (["--set", "kt=0"], "kt"),
    (["--set", "b1=-1"], "b1"), (["--model", "qc3"], "qc3"),
    (["--road", "sine:a=0.01,wl=0"], "wl"), (["--dt", "0.5"], "dt"), (["--seed", "-1"], "seed"),
    (["--road", "bump:h=1,l=0.5"], "h <= l/2"),
]


@pytest.mark.parametrize("args,word", SIMULATE_ERRORS)
def test_simulate_errors_write_nothing(tmp_path, capsys, args, word):
    d = bad_inputs(tmp_path / "in")
    work = tmp_path / "work"
    work.mkdir()
    code, out, err = qcar(capsys, "simulate", "--out", work / "out",
                          *[a.format(d=d) for a in args])
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert word in err
    assert list(work.iterdir()) == []  # no output folder, no staging leftovers


def test_a_valid_but_overflowing_mass_is_exit_1_naming_the_metric(tmp_path, capsys):
    """mu = 1e-320 is a valid mass (> 0) whose 1/mu overflows: no response. Exit 1, one line that
    names a metric that is not finite, nothing written (it was an internal LinAlgError)."""
    work = tmp_path / "work"
    work.mkdir()
    code, out, err = qcar(capsys, "simulate", "--out", work / "o", "--set", "mu=1e-320", "--duration", "1")
    assert code == 1
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "metric" in err and "not finite" in err and "LinAlgError" not in err
    assert list(work.iterdir()) == []


def test_qcar_model_of_an_overflowing_mass_is_exit_1_and_prints_nothing(capsys):
    code, out, err = qcar(capsys, "model", "--set", "mu=1e-320")
    assert code == 1 and out == ""
    assert len(err.strip().splitlines()) == 1 and "not finite" in err and "LinAlgError" not in err


def test_csv_road_too_short_for_the_drive(tmp_path, capsys):
    d = bad_inputs(tmp_path / "in")
    pd.DataFrame({"x": [0.0, 5.0], "z": [0.0, 0.0]}).to_csv(d / "short.csv", index=False)
    code, _, err = qcar(capsys, "simulate", "--out", tmp_path / "o", "--road", f"csv:{d}/short.csv")
    assert code == 2 and "long" in err and not (tmp_path / "o").exists()


@pytest.mark.parametrize("args", [["comfort", "{d}/nan.csv"], ["simulate", "--set", "ms=-1"]])
def test_errors_through_a_real_process(tmp_path, args):
    d = bad_inputs(tmp_path / "in")
    r = subprocess.run([sys.executable, "-m", "qcar", *[a.format(d=d) for a in args],
                        *(["--out", str(tmp_path / "o")] if args[0] == "simulate" else [])],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()
