"""``qcar optimize --control skyhook|groundhook|hybrid``: the law's gains tuned as design variables
over the exact simulator, judged against independent simulations of the passive car and of the law
at its default gains, and replayed from the written ``design.toml``."""
import json

import pytest
from conftest import qcar

SHORT = ("--duration", "1", "--lead-in", "0.5")


def _metrics(tmp, name, *args):
    """``metrics.json`` of ``qcar simulate`` with ``args`` on the short record."""
    out = tmp / name
    p = qcar("simulate", *SHORT, *args, "--out", out)
    assert p.returncode == 0, p.stderr
    return json.loads((out / "metrics.json").read_text())


def _peaks(m):
    """The three peak measures the default limits hold (m, m, -), from ``metrics.json``."""
    return {"susp_defl": m["suspension"]["defl_max"], "seat_defl": m["seat_suspension"]["defl_max"],
            "tire_load": m["tire"]["load_ratio_max"]}


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("skyhook")
    p = qcar("optimize", "--control", "skyhook", *SHORT, "--starts", "2", "--validate", "0",
             "--out", tmp / "o")
    assert p.returncode == 0, p.stderr
    return tmp, json.loads((tmp / "o" / "optimum.json").read_text())


def test_the_tuned_skyhook_beats_the_passive_car_and_the_law_at_its_default_gains(tuned):
    tmp, doc = tuned
    assert doc["status"] == "optimal" and doc["design"] == ["c_sky", "c_min", "c_max"]
    a_w = doc["objective"]["optimal"]
    passive = _metrics(tmp, "passive")
    default = _metrics(tmp, "default", "--control", "skyhook")
    assert a_w <= passive["seat"]["wrms"] * (1 - 0.05)  # well below: the law pays for its sensor
    assert a_w <= default["seat"]["wrms"]
    # the default limits are the passive nominal car's own peaks, measured apart here
    lim = {c["name"]: c["limit"] for c in doc["constraints"]}
    for name, value in _peaks(passive).items():
        assert lim[name] == pytest.approx(value, rel=1e-12)


def test_the_written_design_replays_the_same_car(tuned):
    tmp, doc = tuned
    text = (tmp / "o" / "design.toml").read_text()
    assert 'control = "skyhook:' in text and "c_sky" not in text.split("[parameters]")[1]
    m = _metrics(tmp, "replay", "--design", tmp / "o" / "design.toml")
    assert m["seat"]["wrms"] == pytest.approx(doc["objective"]["optimal"], rel=1e-9, abs=0)
    assert m["control"]["spec"] == doc["control"]["spec"]
    p = doc["parameters"]
    assert m["control"]["parameters"] == {k: p[k] for k in ("c_sky", "c_min", "c_max")}
    # the limits hold on the replay by the 0.1 % rule
    lim = {c["name"]: c["limit"] for c in doc["constraints"]}
    for name, value in _peaks(m).items():
        assert value <= lim[name] * (1 + 1e-3), name
    assert p["c_min"] <= p["c_max"]


def test_c_min_stays_below_c_max_where_the_boxes_overlap(tmp_path):
    """Boxes that allow c_min > c_max (c_min 1,500-6,000, c_max 0-2,500): the optimum keeps
    the order (SLSQP's linear constraint, the screen's samples repaired)."""
    p = qcar("optimize", "--control", "hybrid", "--design", "c_min,c_max", "--bounds", "c_min=1500:6000",
             "--bounds", "c_max=0:2500", *SHORT, "--starts", "2", "--validate", "0", "--out", tmp_path / "o")
    assert p.returncode in (0, 1), p.stderr
    doc = json.loads((tmp_path / "o" / "optimum.json").read_text())
    values = doc["parameters"] or doc["last_iterate"]["parameters"]
    assert 1500 <= values["c_min"] <= values["c_max"] <= 2500
    assert doc["control"]["parameters"]["c_min"] == values["c_min"]


@pytest.mark.parametrize("args,needle", [
    (["--design", "b2", "--control", "skyhook"], "the controlled damper replaces b2"),
    (["--design", "c_sky"], "c_sky is a semi-active law's gain: it needs --control skyhook or hybrid"),
    (["--design", "c_ground", "--control", "skyhook"], "c_ground is a semi-active law's gain"),
    (["--control", "groundhook", "--method", "collocation"], "use --method shooting"),
    (["--control", "skyhook", "--design", "c_min", "--bounds", "c_min=5000:6000"], "c_min <= c_max"),
    (["--control", "lqr"], "qcar optimize tunes passive cars, semi-active laws and the active bound"),
])
def test_bad_tuning_requests_are_refused_before_any_work(args, needle, cli, tmp_path):
    code, out, err = cli("optimize", *args, *SHORT, "--out", tmp_path / "o")
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_pareto_refuses_a_semi_active_law(cli, tmp_path):
    code, out, err = cli("pareto", "--tradeoff", "tire_load", "--control", "skyhook", *SHORT,
                         "--out", tmp_path / "o")
    assert code == 2 and "tune the law with qcar optimize" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_the_tuned_skyhook_on_the_default_scenario(tmp_path):
    """The default 4 s record: the tuned sky-hook under the passive nominal car's peaks beats the
    passive car's optimum there (0.30838 m/s^2, measured with the default global phase)."""
    p = qcar("optimize", "--control", "skyhook", "--validate", "0", "--out", tmp_path / "o")
    assert p.returncode == 0, p.stderr
    doc = json.loads((tmp_path / "o" / "optimum.json").read_text())
    m = json.loads((tmp_path / "o" / "optimum.json").read_text())["measures"]["optimal"]
    assert doc["objective"]["optimal"] < 0.30838
    lim = {c["name"]: c["limit"] for c in doc["constraints"]}
    assert all(m[n] <= lim[n] * (1 + 1e-3) for n in lim)
