"""The CLI's happy path for simulate, and its one-line errors."""
import json

import pytest
from conftest import qcar


def test_simulate_writes_contract_files(tmp_path):
    out = tmp_path / "sim"
    r = qcar("simulate", "--out", str(out))
    assert r.returncode == 0, r.stderr
    for name in ("timeseries.csv", "metrics.json", "road_profile.png", "seat_response.png",
                 "tire_deflection.png"):
        assert (out / name).is_file(), name
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    for col in ("t", "road", "seat_disp", "seat_acc", "body_disp", "body_acc", "wheel_disp",
                "seat_defl", "susp_defl", "tire_defl", "tire_force"):
        assert col in header
    doc = json.loads((out / "metrics.json").read_text())
    for section, keys in {
        "seat": ("acc_max", "acc_rms", "disp_max", "disp_rms", "wrms", "vdv", "mtvv",
                 "crest_factor", "comfort"),
        "body": ("acc_max", "acc_rms", "disp_max", "disp_rms", "wrms"),
        "seat_suspension": ("defl_max", "defl_rms"),
        "suspension": ("defl_max", "defl_rms"),
        "tire": ("defl_max", "defl_rms", "load_max", "load_rms", "load_ratio_max"),
        "stationary": ("seat_wrms", "seat_acc_rms", "seat_defl_rms", "susp_defl_rms", "tire_load_rms"),
    }.items():
        assert set(keys) <= set(doc[section]), section


@pytest.mark.parametrize("args", [
    ["simulate", "--speed", "-5"],
    ["simulate", "--road", "iso8608:Q"],
    ["simulate", "--set", "ms=-1"],
    ["simulate", "--set", "mx=3"],
    ["simulate", "--set", "k2=nan"],
    ["simulate", "--duration", "0"],
    ["simulate", "--road", "bump:h=0.05,q=1"],
    ["simulate", "--nope"],
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, args):
    out = tmp_path / "out"
    r = qcar(*args, "--out", str(out))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
