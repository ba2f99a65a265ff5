"""``qcar optimize --control active-bound``: the files a user reads, re-simulated from the force
file with the exact stepper, and the options a bound would ignore refused before any work."""
import csv
import json

import numpy as np
import pytest
from qcar.models.linear import simulate
from qcar.models.scenario import Scenario
from qcar.models.vehicle import SEAT3
from qcar.optimizer.formulation.objectives import CONSTRAINTS, OBJECTIVES

SHORT = ("--duration", "1", "--lead-in", "0.5", "--grid-rate", "100")


def _columns(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_the_bound_writes_its_force_and_the_force_resimulates_to_its_figures(cli, tmp_path):
    out = tmp_path / "b"
    code, stdout, err = cli("optimize", "--control", "active-bound:force_max=500", *SHORT, "--out", out)
    assert code == 0, err
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal" and doc["solver"]["method"] == "active-bound"
    c = doc["control"]
    assert c["spec"] == "active-bound:force_max=500" and c["parameters"] == {"force_max": 500.0}
    for key in ("force_rms", "force_peak", "power_mean", "energy_supplied_J", "energy_net_J"):
        assert np.isfinite(c[key])
    assert not (out / "design.toml").exists()  # nothing tuned
    for f in ("actuator_force.png", "force_velocity.png", "actuator_force.csv"):
        assert (out / f).exists()
    # the force over the whole grid (lead-in included) drives the passive car's exact stepper
    force = _columns(out / "actuator_force.csv")
    sc = Scenario(duration_s=1.0, lead_in_s=0.5)
    assert np.allclose(force["t"], sc.grid(), atol=1e-12)
    assert np.abs(force["actuator_force"]).max() <= 500.0 * (1 + 1e-9)
    sim = simulate(SEAT3, None, sc, force=force["actuator_force"])
    aw = OBJECTIVES["wrms"].from_samples(sim.signals["seat_wacc"][0], sc.dt)
    assert doc["objective"]["optimal"] == pytest.approx(aw, rel=1e-9)
    assert aw < doc["objective"]["nominal"]
    load = SEAT3.static_wheel_load(SEAT3.nominal)
    for lim in doc["constraints"]:
        m = CONSTRAINTS[lim["name"]]
        y = sim.signals[m.signal][0] / (load if m.per_static_load else 1.0)
        assert float(m.peak(y)) <= lim["limit"] * 1.001
    ts = _columns(out / "optimal.csv")
    assert np.array_equal(ts["actuator_force"], force["actuator_force"][sc.lead_steps:])
    # P = -d v from the file's own columns
    p = -ts["actuator_force"] * (ts["body_vel"] - ts["wheel_vel"])
    assert c["energy_net_J"] == pytest.approx(np.trapezoid(p, dx=sc.dt), rel=1e-6, abs=1e-9)
    assert "actuator: force r.m.s." in stdout


def test_a_passive_optimum_has_no_actuator_column(cli, tmp_path):
    code, _, err = cli("optimize", *SHORT, "--out", tmp_path / "p")
    assert code == 0, err
    with open(tmp_path / "p" / "optimal.csv") as fh:
        assert "actuator_force" not in fh.readline()
    assert "control" not in json.loads((tmp_path / "p" / "optimum.json").read_text())


@pytest.mark.parametrize("extra,needle", [
    (["--design", "k2"], "--design with --control active-bound"),
    (["--method", "shooting"], "--method with --control active-bound"),
    (["--validate", "3"], "--validate with --control active-bound"),
    (["--global", "on"], "--global with --control active-bound"),
    (["--starts", "4"], "--starts with --control active-bound"),
    (["--statistic", "stationary"], "no stationary meaning"),
])
def test_options_a_bound_would_ignore_are_refused_before_any_work(cli, tmp_path, extra, needle):
    code, _, err = cli("optimize", "--control", "active-bound:force_max=500", *SHORT[:4], *extra,
                       "--out", tmp_path / "o")
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_pareto_refuses_the_bound_before_any_work(cli, tmp_path):
    code, _, err = cli("pareto", "--tradeoff", "susp_defl", "--control", "active-bound:force_max=500",
                       *SHORT[:4], "--out", tmp_path / "f")
    assert code == 2 and "qcar pareto and studies do not sweep the bound" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "f").exists()


def test_the_api_solves_the_bound_as_the_command_does(tmp_path):
    import qcar

    res = qcar.optimize(control="active-bound:force_max=300", scenario={"duration_s": 1.0, "lead_in_s": 0.5},
                        grid={"intervals_per_s": 100})
    doc = res.to_dict()
    assert doc["status"] == "optimal" and doc["control"]["parameters"] == {"force_max": 300.0}
    assert doc["objective"]["optimal"] < doc["objective"]["nominal"]
    with pytest.raises(qcar.UsageError, match="--validate with --control active-bound"):
        qcar.optimize(control="active-bound:force_max=300", validate=3)
