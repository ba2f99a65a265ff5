"""``--control`` at the command line: bad specs and rules refused before any work, one line, exit 2."""
import pytest


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--control", "skyhok"], "unknown control law"),
    (["simulate", "--control", "active-bound"], "not a law to simulate"),
    (["simulate", "--control", "semi-active-bound:c_max=5000"], "not a law to simulate"),
    (["optimize", "--control", "lqr:force_max=-2"], "force_max must be > 0"),
    (["pareto", "--tradeoff", "susp_defl", "--control", "skyhook:c_min=9000"], "c_min must be <= c_max"),
])
def test_the_command_line_refuses_bad_specs_before_any_work(args, needle, cli, tmp_path):
    code, out, err = cli(*args, "--out", tmp_path / "o")
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("spec,columns", [
    ("skyhook", ["damper_force", "damper_c"]), ("lqr:force_max=150", ["actuator_force"]), (None, [])])
def test_simulate_writes_the_control_columns_and_section(spec, columns, cli, tmp_path):
    import json

    import numpy as np

    args = ["simulate", "--duration", "1", "--lead-in", "0.5", "--out", tmp_path / "o"]
    code, out, err = cli(*args, *(["--control", spec] if spec else []))
    assert code == 0, err
    head = (tmp_path / "o" / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert head[-len(columns) or len(head):] == columns if columns else head[-1] == "tire_force"
    doc = json.loads((tmp_path / "o" / "metrics.json").read_text())
    if spec is None:
        assert "control" not in doc and not (tmp_path / "o" / "control_force.png").exists()
        return
    c = doc["control"]
    assert c["spec"].startswith(spec.split(":")[0]) and (tmp_path / "o" / "control_force.png").exists()
    data = np.loadtxt(tmp_path / "o" / "timeseries.csv", delimiter=",", skiprows=1)
    force = data[:, head.index(columns[0])]
    v = data[:, head.index("body_vel")] - data[:, head.index("wheel_vel")]
    assert c["force_peak"] == pytest.approx(np.abs(force).max(), rel=1e-8)
    assert c["power_mean"] == pytest.approx(np.mean(-force * v), rel=2e-2)
    if spec == "skyhook":  # a damper only takes energy out
        assert c["energy_supplied_J"] == 0 and c["energy_net_J"] < 0 and "gain" not in c
    else:
        assert c["force_peak"] <= 150 * (1 + 1e-9) and c["saturation_fraction"] > 0
        assert set(c["gain"]) >= {"seat_disp-road", "body_vel", "wk_8"} and c["stationary"]["unsaturated"]
