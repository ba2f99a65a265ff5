"""Fast, helpful infeasibility: when the global phase's screen finds no design within the
limits, an exact epigraph search of each violated limit says how far it is out of reach,
before any long local solve.

The tightest value found is checked by simulating the design it came from here and reading
the peak from the states (x2 - x3 from the body and wheel displacements), not from the
solver; the other limits are checked on the same simulation.
"""
import json

import numpy as np
import pytest
from qcar.models.linear import simulate
from qcar.models.scenario import Scenario
from qcar.models.vehicle import MODELS

SHORT = ("--duration", "1", "--lead-in", "0.5", "--validate", "0", "--quiet")
W = (78 + 325 + 45) * 9.80665  # static wheel load (N), from the masses and g


def peaks(doc, design):
    """Peak |x2 - x3|, |x1 - x2| (m) and |f| / W, max f / W of ``design`` on the run's scenario."""
    model = MODELS[doc["model"]]
    sc = Scenario(**doc["scenario"])
    s = simulate(model, model.params({**doc["vehicle"], **design}), sc).signals
    xr = sc.road_samples()[sc.lead_steps:]
    f = doc["vehicle"]["kt"] * (s["wheel_disp"][0] - xr)  # bt = 0
    return {"susp_defl": np.abs(s["body_disp"][0] - s["wheel_disp"][0]).max(),
            "seat_defl": np.abs(s["seat_disp"][0] - s["body_disp"][0]).max(),
            "tire_load": np.abs(f).max() / W, "lift_off": f.max() / W}


@pytest.mark.parametrize("method", ["collocation", "shooting"])
def test_an_unreachable_limit_is_infeasible_with_the_tightest_found(tmp_path, cli, method):
    out = tmp_path / "o"
    code, stdout, err = cli("optimize", "--method", method, *SHORT, "--limit", "susp_defl=0.008",
                            "--out", out)
    assert code == 1
    (line,) = err.strip().splitlines()
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "infeasible"
    inf = doc["infeasibility"]
    assert inf["limit"] == "susp_defl" and inf["value"] == 0.008 and inf["starts"] >= 2
    # the tightest found, re-simulated from its design: the number is the design's own peak
    p = peaks(doc, inf["design"])
    assert p["susp_defl"] == pytest.approx(inf["tightest_found"], rel=1e-9)
    assert inf["tightest_found"] > 0.008 * 1.001
    # ... with the other limits held (SLSQP's constraint tolerance)
    lim = {c["name"]: c["limit"] for c in doc["constraints"]}
    for c in ("seat_defl", "tire_load", "lift_off"):
        assert p[c] <= lim[c] * (1 + 1e-6), c
    assert (f"no design found with susp_defl <= 0.008 m; the tightest found is "
            f"{inf['tightest_found']:.5g} m with the other limits held") in line
    assert line.startswith("qcar optimize: infeasible: ") and "Traceback" not in err
    assert "status: optimal" not in stdout and not (out / "optimal.csv").exists()
    # no long local solve: no NLP was built, no SLSQP start of the global phase ran
    assert doc["solver"]["nlp_variables"] == 0 and doc["solver"]["global"]["starts"] == 0
    assert doc["verification"]["constraints_ok"] is False


def test_the_search_does_not_claim_infeasibility_within_reach(tmp_path, cli):
    """A limit just above the tightest value found is reachable: the search says nothing
    (the screen alone found no design there), the local solves run as before, and the
    run is optimal, its optimum within the limit on re-simulation here."""
    from conftest import problem_of
    from qcar.optimizer import driver, globalsearch

    sc = Scenario(duration_s=1.0, lead_in_s=0.5)
    tight = problem_of(scenario=sc, limits={"susp_defl": 0.008})
    prob = driver.hold_lift_off(tight)
    cloud = globalsearch.screen_cloud(prob, 64)
    assert np.all(cloud.excess(prob.limits) > 0)  # nothing screened meets it
    record, cand = driver.infeasibility_search(prob, cloud)
    reach = record["tightest_found"]
    near = driver.hold_lift_off(problem_of(scenario=sc, limits={"susp_defl": reach * 1.0005}))
    cloud = globalsearch.screen_cloud(near, 64)
    assert np.all(cloud.excess(near.limits) > 0)
    assert driver.infeasibility_search(near, cloud) is None
    out = tmp_path / "near"
    code, _, err = cli("optimize", "--method", "shooting", *SHORT, "--limit",
                       f"susp_defl={near.limits['susp_defl']!r}", "--out", out)
    assert code == 0, err
    doc = json.loads((out / "optimum.json").read_text())
    assert doc["status"] == "optimal" and "infeasibility" not in doc
    assert peaks(doc, doc["parameters"])["susp_defl"] <= near.limits["susp_defl"] * (1 + 1e-3)
