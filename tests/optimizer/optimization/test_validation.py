"""Validation of a record optimum on unseen road seeds (optimizer/validation.py).

Every value in ``validation`` is recomputed here from an independent
simulation of each seed and the measures' definitions (Wk r.m.s. by the
trapezoid rule, peaks as max |y|).
"""
import json
import math

import numpy as np
import pytest
from conftest import problem_of, qcar
from qcar.models import SEAT3, Scenario, simulate
from qcar.models.parameters import G0
from qcar.optimizer.driver import optimize
from qcar.optimizer.validation import validate

SHORT = Scenario(duration_s=1.0, lead_in_s=1.0, seed=4)


def trapz_rms(y, dt):
    return math.sqrt(dt * (np.sum(y ** 2) - 0.5 * (y[0] ** 2 + y[-1] ** 2)) / (dt * (y.size - 1)))


@pytest.fixture(scope="module")
def shooting_run():
    prob = problem_of(scenario=SHORT)
    return prob, optimize(prob, method="shooting", validate=3)


def test_validation_recomputed_on_unseen_seeds(shooting_run):
    prob, res = shooting_run
    assert res.status == "optimal", res.message
    v = res.validation
    assert v["seeds"] == [5, 6, 7] and SHORT.seed not in v["seeds"]
    gains = []
    for entry, seed in zip(v["per_seed"], v["seeds"]):
        assert entry["seed"] == seed
        for label, p in (("nominal", {}), ("optimal", res.values)):
            sc = Scenario(duration_s=1.0, lead_in_s=1.0, seed=seed)
            sim = simulate(SEAT3, {**prob.base, **p}, sc)
            got = entry[label]
            assert got["objective"] == pytest.approx(trapz_rms(sim.signals["seat_wacc"][0], sc.dt),
                                                     rel=1e-9)
            assert got["susp_defl"] == pytest.approx(np.abs(sim.signals["susp_defl"][0]).max(), rel=1e-12)
            assert got["tire_load"] == pytest.approx(
                np.abs(sim.signals["tire_force"][0]).max() / (448.0 * G0), rel=1e-9)
        gain = 100 * (1 - entry["optimal"]["objective"] / entry["nominal"]["objective"])
        assert entry["improvement_pct"] == pytest.approx(gain, rel=1e-9)
        gains.append(gain)
        exceeded = [c for c, lim in prob.limits.items() if entry["optimal"][c] > lim >= entry["nominal"][c]]
        assert entry["exceeded"] == exceeded
    assert v["improvement_pct"]["mean"] == pytest.approx(np.mean(gains))
    assert v["improvement_pct"]["min"] == pytest.approx(min(gains))
    assert v["improvement_pct"]["max"] == pytest.approx(max(gains))
    assert v["seeds_exceeding_limit_nominal_met"] == sum(bool(e["exceeded"]) for e in v["per_seed"])


def test_warning_when_the_unseen_gain_is_much_smaller():
    prob = problem_of(scenario=SHORT)
    # the nominal design "as optimum" gains nothing anywhere: against a 10 % training gain, warn
    v = validate(prob, {}, 2, 10.0)
    assert v["improvement_pct"]["mean"] == pytest.approx(0.0, abs=1e-12)
    assert v["warning"] and "10.0%" in v["warning"]
    assert validate(prob, {}, 2, 0.0)["warning"] is None


def test_cli_validate_line_and_off(tmp_path):
    base = ["optimize", "--method", "shooting", "--duration", "1", "--lead-in", "1"]
    r = qcar(*base, "--validate", "2", "--out", str(tmp_path / "a"))
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "a" / "optimum.json").read_text())
    assert len(doc["validation"]["per_seed"]) == 2
    assert [ln for ln in r.stdout.splitlines() if ln.startswith("validation on 2 unseen seeds")]
    r = qcar(*base, "--validate", "0", "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "b" / "optimum.json").read_text())["validation"] is None


@pytest.mark.parametrize("args", [["--validate", "-1"], ["--statistic", "stationary", "--validate", "3"]])
def test_cli_validate_bad_input(tmp_path, args):
    r = qcar("optimize", *args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
