"""Reusable designs: design.toml, simulate --design, optimize --start, qcar model,
and VehicleModel.state_space against independent references (scipy.signal.lsim,
python-control, the mass/damping/stiffness eigenproblem written here)."""
import json
import math

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pytest
from qcar.models import SEAT3
from qcar.models.linear import simulate
from qcar.models.scenario import Scenario
from qcar.models.vehicle import OUTPUTS, QC2
from qcar.optimizer import designfile
from qcar.optimizer.cli import main
from scipy import signal
from scipy.linalg import eig


@pytest.fixture(scope="module")
def shooting_run(tmp_path_factory):
    """One quick optimize (the shooting reference, about 3 s) with its design.toml; what it
    printed is kept beside the folder (stdout.txt)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("opt") / "o"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["optimize", "--method", "shooting", "--out", str(out)])
    assert code == 0
    (out.parent / "stdout.txt").write_text(printed.getvalue())
    return out


def test_optimize_writes_the_complete_design(shooting_run):
    doc = json.loads((shooting_run / "optimum.json").read_text())
    data = tomllib.loads((shooting_run / "design.toml").read_text())
    assert data["model"] == "seat3"
    assert set(data["parameters"]) == set(SEAT3.parameters)
    for n, v in doc["parameters"].items():
        assert data["parameters"][n] == v  # exact round trip (repr)
    for n, v in doc["vehicle"].items():
        if n not in doc["parameters"]:
            assert data["parameters"][n] == v


def test_simulate_design_file_reproduces_the_optimum(shooting_run, tmp_path, cli):
    code, _, err = cli("simulate", "--design", shooting_run / "design.toml", "--out", tmp_path / "s")
    assert code == 0, err
    doc = json.loads((shooting_run / "optimum.json").read_text())
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert m["seat"]["wrms"] == pytest.approx(doc["objective"]["optimal"], rel=1e-12)
    assert m["parameters"]["b1"] == doc["parameters"]["b1"]


def test_set_line_is_equivalent(shooting_run, tmp_path, cli):
    """The printed --set line gives the same design as the file."""
    out = (shooting_run.parent / "stdout.txt").read_text()
    line = next(ln for ln in out.splitlines() if ln.startswith("as options: "))
    sets = line.removeprefix("as options: ").split()
    assert sets[0::2] == ["--set"] * 4
    code, _, _ = cli("simulate", *sets, "--out", tmp_path / "s")
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    doc = json.loads((shooting_run / "optimum.json").read_text())
    assert m["seat"]["wrms"] == pytest.approx(doc["objective"]["optimal"], rel=1e-12)


def test_design_file_is_a_study_parameters_table(shooting_run, tmp_path, cli):
    design = (shooting_run / "design.toml").read_text()
    study = tmp_path / "s.toml"
    study.write_text('name = "reuse"\nkind = "grid"\nmodel = "seat3"\n'
                     '[[vary]]\nname = "speed_kmh"\nvalues = [40]\n'
                     + design[design.index("\n[parameters]") + 1:])
    code, _, err = cli("study", study, "--out", tmp_path / "r", "--quiet")
    assert code == 0, err
    rows = (tmp_path / "r" / "cases.csv").read_text().splitlines()
    header, row = rows[0].split(","), rows[1].split(",")
    doc = json.loads((shooting_run / "optimum.json").read_text())
    assert float(row[header.index("seat_wrms")]) == pytest.approx(doc["objective"]["optimal"], rel=1e-9)


def test_optimize_start_from_the_optimum_converges_at_once(shooting_run, tmp_path, cli):
    code, _, _ = cli("optimize", "--method", "shooting", "--start", shooting_run / "design.toml",
                      "--out", tmp_path / "o")
    assert code == 0
    first = json.loads((shooting_run / "optimum.json").read_text())
    again = json.loads((tmp_path / "o" / "optimum.json").read_text())
    assert again["start"]["values"] == first["parameters"]
    # verified outcomes, not the solver's path: optimal, and no worse than the start design
    assert again["status"] == "optimal"
    assert again["objective"]["optimal"] <= first["objective"]["optimal"] * (1 + 1e-9)
    assert again["objective"]["optimal"] == pytest.approx(first["objective"]["optimal"], rel=1e-4)
    assert all(c["margin"] >= -1e-3 for c in again["constraints"])


#: A 1 s record: collocation from this run's own optimum, under the exact limits, ended in
#: a worse local optimum before the start was a candidate (0.217053 against 0.216905).
SHORT = ["--duration", "1", "--lead-in", "0.5", "--validate", "0", "--quiet"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """The default collocation run (global phase on) on a 1 s record, with its design.toml."""
    out = tmp_path_factory.mktemp("short") / "o"
    assert main(["optimize", *SHORT, "--out", str(out)]) == 0
    return out


def _verified_objective(run_dir, doc):
    """The design's a_w, simulated again here from the written design.toml (the exact
    simulator, not the optimizer's record) over the run's scenario."""
    from qcar.models.metrics import evaluate

    sc = Scenario(**{k: doc["scenario"][k] for k in ("duration_s", "lead_in_s")})
    params = tomllib.loads((run_dir / "design.toml").read_text())["parameters"]
    return float(np.ravel(evaluate(SEAT3, params, sc, stationary=False)["seat_wrms"])[0])


def test_a_start_is_never_lost(short_run, tmp_path, cli):
    """--start from a verified optimum: the result is no worse than that design (it is a
    candidate, and wins when the solve from it ends worse), and the global phase stays off."""
    first = json.loads((short_run / "optimum.json").read_text())
    code, _, err = cli("optimize", *SHORT, "--start", short_run / "design.toml", "--out", tmp_path / "o")
    assert code == 0, err
    again = json.loads((tmp_path / "o" / "optimum.json").read_text())
    assert again["status"] == "optimal"
    f0, f1 = _verified_objective(short_run, first), _verified_objective(tmp_path / "o", again)
    assert f0 == pytest.approx(first["objective"]["optimal"], rel=1e-9)
    assert f1 <= f0 * (1 + 1e-9), (f0, f1)
    assert again["objective"]["optimal"] == pytest.approx(f1, rel=1e-9)
    assert "global" not in again["solver"]          # off by default with --start
    assert again["start"]["objective"] == pytest.approx(f0, rel=1e-9) and again["start"]["max_excess"] <= 1e-3
    if again["solver"]["result_from"] == "start":
        assert again["parameters"] == first["parameters"]
    for c in again["constraints"]:
        assert c["margin"] >= -1e-3


def test_a_start_with_the_global_phase_is_one_more_candidate(short_run, tmp_path, cli):
    first = json.loads((short_run / "optimum.json").read_text())
    code, _, err = cli("optimize", *SHORT, "--start", short_run / "design.toml", "--global", "on",
                       "--out", tmp_path / "o")
    assert code == 0, err
    again = json.loads((tmp_path / "o" / "optimum.json").read_text())
    g = again["solver"]["global"]
    assert [c["source"] for c in g["candidates"]].count("start") == 1 and g["starts"] == 3
    assert again["status"] == "optimal"
    assert _verified_objective(tmp_path / "o", again) <= first["objective"]["optimal"] * (1 + 1e-9)


@pytest.mark.parametrize("extra,words", [
    (["--starts", "3"], ["--starts", "--start", "--global on"]),
    (["--starts", "3", "--global", "off"], ["--starts", "--global off"]),
    (["--statistic", "stationary"], ["--start", "stationary"]),
])
def test_an_option_that_would_be_ignored_is_an_error(short_run, tmp_path, cli, extra, words):
    code, out, err = cli("optimize", *SHORT, "--start", short_run / "design.toml", *extra,
                         "--out", tmp_path / "x")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert all(w in err for w in words), err
    assert "Traceback" not in err and not (tmp_path / "x").exists()


def test_the_driver_and_the_command_line_share_the_global_rule():
    from conftest import problem_of
    from qcar.optimizer.driver import optimize
    from qcar.optimizer.errors import UsageError
    from qcar.optimizer.spec import global_plan

    assert global_plan(None, None) == (True, None) and global_plan(None, None, start=True) == (False, None)
    assert global_plan(True, 4, start=True) == (True, 4) and global_plan(False, None) == (False, None)
    assert global_plan(None, None, statistic="stationary") == (False, None)
    for kw in ({"starts": 0}, {"starts": 2, "start": True}, {"global_phase": False, "starts": 2},
               {"global_phase": True, "statistic": "stationary"}, {"start": True, "cases": True}):
        with pytest.raises(UsageError):
            global_plan(kw.pop("global_phase", None), kw.pop("starts", None), **kw)
    prob = problem_of(scenario=Scenario(duration_s=0.2, lead_in_s=0.1))
    with pytest.raises(UsageError, match="--starts"):   # before any work
        optimize(prob, global_phase=False, starts=3)


@pytest.mark.parametrize("text,extra,word", [
    ('model = "seat3"\n[parameters]\nb9 = 1.0\n', [], "b9"),
    ('model = "qc2"\n[parameters]\nb2 = 1.0\n', ["--model", "seat3"], "qc2"),
    ('model = "seat3"\nspeed = 3\n[parameters]\nb1 = 1.0\n', [], "speed"),
    ('model = "seat3"\n[parameters]\nb1 = "soft"\n', [], "b1"),
    ('model = "seat3"\n[parameters]\nb1 = -5.0\n', [], "b1"),
])
def test_bad_design_file_is_one_line_exit_2(tmp_path, cli, text, extra, word):
    f = tmp_path / "d.toml"
    f.write_text(text)
    code, out, err = cli("simulate", "--design", f, *extra, "--out", tmp_path / "x")
    assert code == 2 and word in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_design_file_brings_its_model(tmp_path, cli):
    f = tmp_path / "d.toml"
    f.write_text(designfile.text("qc2", {**QC2.nominal, "k2": 30000.0}))
    code, _, err = cli("simulate", "--design", f, "--out", tmp_path / "s")
    assert code == 0, err
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert m["model"] == "qc2" and m["parameters"]["k2"] == 30000.0


def test_start_with_other_fixed_parameters_is_rejected(tmp_path, cli):
    f = tmp_path / "d.toml"
    f.write_text(designfile.text("seat3", {**SEAT3.nominal, "ms": 400.0}))
    code, _, err = cli("optimize", "--start", f, "--out", tmp_path / "x")
    assert code == 2 and "ms=400" in err and not (tmp_path / "x").exists()


def mck(p, seat=True):
    """Mass, damping and stiffness matrices written from the free-body diagrams."""
    if seat:
        m = np.diag([p["mp"], p["ms"], p["mu"]])
        c = np.array([[p["b1"], -p["b1"], 0], [-p["b1"], p["b1"] + p["b2"], -p["b2"]],
                      [0, -p["b2"], p["b2"] + p["bt"]]])
        k = np.array([[p["k1"], -p["k1"], 0], [-p["k1"], p["k1"] + p["k2"], -p["k2"]],
                      [0, -p["k2"], p["k2"] + p["kt"]]])
    else:
        m = np.diag([p["ms"], p["mu"]])
        c = np.array([[p["b2"], -p["b2"]], [-p["b2"], p["b2"] + p["bt"]]])
        k = np.array([[p["k2"], -p["k2"]], [-p["k2"], p["k2"] + p["kt"]]])
    return m, c, k


@pytest.mark.parametrize("name,seat", [("seat3", True), ("qc2", False)])
def test_qcar_model_prints_parameters_and_modes(cli, name, seat):
    model = SEAT3 if seat else QC2
    code, out, _ = cli("model", "--model", name)
    assert code == 0
    for n in model.parameters:
        assert any(line.split()[:1] == [n] for line in out.splitlines()), n
    assert "N s/m" in out and "775:3100" in out and ("425:1700" in out) == seat
    m, c, k = mck(model.nominal, seat)
    n = m.shape[0]
    # first-order form of M x'' + C x' + K x = 0, solved as a generalized eigenproblem
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -c]])
    b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), m]])
    lam = eig(a, b, right=False)
    ref = sorted(abs(x) / (2 * math.pi) for x in lam if x.imag > 0)
    printed = [float(line.split()[1]) for line in out.splitlines() if line.strip()[:2].rstrip(":").isdigit()]
    assert printed == pytest.approx(ref, abs=1e-4)
    if seat:
        assert printed == pytest.approx([1.10, 1.98, 10.82], abs=0.005)


def start_state(sc):
    """The simulator's start: every mass at the road height, moving with the road."""
    z0, v0 = sc.start_road()
    return np.array([z0] * 3 + [v0] * 3)


@pytest.mark.parametrize("bt", [0.0, 300.0])
def test_state_space_matches_the_exact_simulator(bt):
    """lsim of the StateSpace (linear interpolation of the road, as the simulator's hold)
    against models.simulate on a sine road, every output."""
    sc = Scenario(road="sine:a=0.01,wl=3", duration_s=2.0, lead_in_s=0.0)
    sim = simulate(SEAT3, {"bt": bt}, sc)
    sys_ = SEAT3.state_space({"bt": bt})
    assert sys_.output_names == OUTPUTS and sys_.B.shape[1] == (2 if bt else 1)
    road = sc.make_road()
    x = sc.speed * sim.t
    u = road.height(x)
    if bt:
        u = np.column_stack([u, np.gradient(u, sc.dt)])  # u is already a function of time
    _, y, _ = signal.lsim(sys_, u, sim.t, X0=start_state(sc))
    for i, name in enumerate(OUTPUTS):
        ref = sim.signals[name][0]
        scale = np.abs(ref).max()
        assert np.abs(y[:, i] - ref).max() <= 2e-3 * scale + 1e-12, name


def test_control_state_space_matches_the_simulator():
    import control

    sc = Scenario(road="sine:a=0.01,wl=3", duration_s=2.0, lead_in_s=0.0)
    sim = simulate(SEAT3, {}, sc)
    cs = SEAT3.control_state_space()
    assert list(cs.output_labels) == list(OUTPUTS) and cs.input_labels == ["road_height"]
    u = sc.make_road().height(sc.speed * sim.t)
    resp = control.forced_response(cs, sim.t, u, X0=start_state(sc))
    acc = np.asarray(resp.outputs[OUTPUTS.index("seat_acc")])
    ref = sim.signals["seat_acc"][0]
    assert np.abs(acc - ref).max() <= 2e-3 * np.abs(ref).max()
    # and the DC gain: a road lifted by 1 m lifts every mass by 1 m
    dc = control.dcgain(cs)
    assert dc[OUTPUTS.index("seat_disp")] == pytest.approx(1.0)
