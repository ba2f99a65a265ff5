"""The pipeline spec -> problem -> method -> verified result -> files: one simulation
per design and purpose, writers that never simulate, one executor for studies and sweeps."""
import csv
import importlib
import io
import json

import numpy as np
import pytest
from conftest import run_cli

# the exact LTI simulator module (qcar.models.simulate is the function)
sim_mod = importlib.import_module("qcar.models.linear")

SHORT = ["--duration", "0.5", "--lead-in", "0.2", "--grid-rate", "50"]


@pytest.fixture
def simulations(monkeypatch):
    """Every call of the exact simulator, wherever it is imported, as (designs, outputs)."""
    import qcar.optimizer.collocation as colloc
    import qcar.optimizer.problem as problem

    calls = []
    real = sim_mod.simulate

    def counted(model, params=None, scenario=None, outputs=sim_mod.OUTPUTS, *a, **k):
        p = model.params(params)
        n = max([np.size(v) for v in p.values()] + [1])
        designs = [tuple(float(np.broadcast_to(p[x], (n,))[i]) for x in model.tunable) for i in range(n)]
        calls.append((designs, tuple(outputs)))
        return real(model, params, scenario, outputs, *a, **k)

    # shooting simulates through optimizer.lockstep, which looks models.linear.simulate
    # up at each call: patching sim_mod counts those calls too
    for mod in (sim_mod, problem, colloc):
        monkeypatch.setattr(mod, "simulate", counted)
    return calls


@pytest.mark.parametrize("global_phase", ["off", "on"])
def test_optimize_simulates_each_design_once(tmp_path, capsys, simulations, global_phase):
    """State scales, back-off checks, verification and the CSVs share one simulation per
    design: the nominal design once (the problem's), the optimum once (the verification's).
    The global phase's SLSQP runs simulate for their own purpose (solving), on their own
    few signals."""
    out = tmp_path / "o"
    # --validate 0: the check on unseen seeds simulates other roads, a purpose of its own
    # (tests/optimizer/optimization/test_validation.py)
    code, _, err = run_cli(capsys, "optimize", *SHORT, "--global", global_phase, "--validate", "0",
                           "--out", str(out))
    assert code == 0, err
    doc = json.loads((out / "optimum.json").read_text())
    nominal = tuple(doc["nominal_parameters"][n] for n in doc["design"])
    optimum = tuple(doc["parameters"][n] for n in doc["design"])
    full = [d for ds, outs in simulations if set(outs) >= {"seat_disp", "tire_force", "wheel_vel"}
            for d in ds]
    # every signal: each design once (the problem's nominal first, the verified optimum last;
    # between them any design the back-off checked or the global candidate replaced)
    assert len(full) == len(set(full)) and full[0] == nominal and full[-1] == optimum, full
    if global_phase == "off":  # nothing else is simulated at all
        assert len(simulations) == len(full), simulations
    # and the files hold those simulations: the optimal CSV's peak is the re-simulated one
    rows = list(csv.DictReader(io.StringIO((out / "optimal.csv").read_text())))
    peak = max(abs(float(r["susp_defl"])) for r in rows)
    (c,) = [c for c in doc["constraints"] if c["name"] == "susp_defl"]
    assert peak == pytest.approx(c["optimal"], rel=1e-9)


def test_verify_keeps_its_simulation():
    from conftest import problem_of
    from qcar.models.scenario import Scenario
    from qcar.optimizer.driver import verify
    from qcar.optimizer.methods import make_method

    prob = problem_of(scenario=Scenario(duration_s=0.5, lead_in_s=0.2))
    sol = make_method("shooting", prob).solve(prob.limits)
    res = verify(prob, sol)
    assert res.simulation.n_designs == 1
    # its measures are those of its own simulation, not of another run
    peak = float(np.abs(res.simulation.signals["susp_defl"][0]).max())
    assert res.resim["susp_defl"] == peak


def test_methods_share_one_protocol_and_accept_starts():
    """Collocation and shooting solve the same problem through solve(limits, start);
    a start from the other's solution lands on (nearly) the same design."""
    from conftest import problem_of
    from qcar.models.scenario import Scenario
    from qcar.optimizer.collocation import Grid
    from qcar.optimizer.methods import Method, make_method

    prob = problem_of(scenario=Scenario(duration_s=0.5, lead_in_s=0.2), design="b2,k2")
    col = make_method("collocation", prob, Grid(intervals_per_s=100))
    sho = make_method("shooting", prob)
    assert isinstance(col, Method) and isinstance(sho, Method)
    a = col.solve(col.limits())
    b = sho.solve(sho.limits(), start=a)
    assert a.success and b.success
    for n in ("b2", "k2"):
        assert b.values[n] == pytest.approx(a.values[n], rel=0.05)
    warm = col.solve(col.limits(), start=a)  # from its own optimum, primal and dual
    assert warm.success and warm.iterations < a.iterations
    assert warm.values["b2"] == pytest.approx(a.values["b2"], rel=1e-6)


def _square(x):
    from qcar.optimizer.executor import report

    report(f"did {x}")
    return x * x


@pytest.mark.parametrize("jobs", [1, 2])
def test_one_executor_maps_in_order_and_relays_progress(jobs):
    from qcar.optimizer.executor import Executor

    seen = []
    ex = Executor(jobs)
    assert ex.map(_square, [3, 1, 2], progress=seen.append) == [9, 1, 4]
    assert sorted(seen) == ["did 1", "did 2", "did 3"]


def test_studies_and_sweeps_use_the_one_executor():
    import qcar.optimizer.pareto.sweep as sweep
    import qcar.optimizer.study.cases as runner
    import qcar.optimizer.study.run as run
    from qcar.optimizer.executor import Executor

    assert run.Executor is Executor and runner.Executor is Executor and sweep.Executor is Executor
