"""The exact LTI time stepper against independent references.

* scipy.integrate.solve_ivp on an ODE written here by hand from the paper's
  equations (1)-(3), with the physical sign on the tyre term of (3):
  mu x3'' - k2 (x2 - x3) - b2 (x2' - x3') + kt (x3 - xr) + bt (x3' - xr') = 0
  (the paper prints - kt (x3 - xr), which is unstable);
* the step response's final value and the analytic DC gain -C A^-1 B + D;
* batched designs against single runs.
"""
import numpy as np
import pytest
from qcar.models import QC2, SEAT3, Scenario, simulate
from scipy.integrate import solve_ivp


def paper_rhs(p, seat):
    """Right-hand side of eqs. (1)-(3) (corrected), states [x, x']; xr, xr' given."""
    def rhs(x, xr, vr):
        if seat:
            x1, x2, x3, v1, v2, v3 = x
            f1 = p["k1"] * (x1 - x2) + p["b1"] * (v1 - v2)
        else:
            x2, x3, v2, v3 = x
            f1 = 0.0
        f2 = p["k2"] * (x2 - x3) + p["b2"] * (v2 - v3)
        ft = p["kt"] * (x3 - xr) + p["bt"] * (v3 - vr)
        a2 = (f1 - f2) / p["ms"]          # eq. (2): ms x2'' - k1(x1-x2) - b1(..) + k2(x2-x3) + b2(..) = 0
        a3 = (f2 - ft) / p["mu"]          # eq. (3), corrected sign on kt
        if seat:
            a1 = -f1 / p["mp"]            # eq. (1): mp x1'' + b1(x1'-x2') + k1(x1-x2) = 0
            return [v1, v2, v3, a1, a2, a3]
        return [v2, v3, a2, a3]
    return rhs


def reference(model, overrides, scenario):
    """solve_ivp through the simulator's own (piecewise-linear) road samples.

    The road is linear between samples, so the ODE is smooth between the
    samples where the slope changes; integrate piece by piece between those
    kinks so the error control never straddles one.
    """
    p = {**model.nominal, **overrides}
    seat = model is SEAT3
    rhs = paper_rhs(p, seat)
    t = scenario.grid()
    u = scenario.road_samples()
    slope = np.diff(u) / np.diff(t)
    kinks = np.flatnonzero(np.abs(np.diff(slope)) > 1e-12 * max(1.0, np.abs(slope).max())) + 1
    breaks = np.unique(np.concatenate([[0], kinks, [t.size - 1]]))
    ndof = 3 if seat else 2
    x = np.zeros(2 * ndof)
    x[:ndof] = u[0]  # settled on the road, at rest (the simulator's documented start)
    states = np.empty((t.size, 2 * ndof))
    states[0] = x
    for i0, i1 in zip(breaks[:-1], breaks[1:]):
        k = slice(i0, i1 + 1)
        s = slope[i0]  # constant on [t[i0], t[i1]]

        def f(tt, xx, i0=i0, s=s):
            return rhs(xx, u[i0] + s * (tt - t[i0]), s)

        sol = solve_ivp(f, (t[i0], t[i1]), x, method="DOP853", t_eval=t[k],
                        rtol=1e-11, atol=1e-14)
        assert sol.success
        states[k] = sol.y.T
        x = sol.y[:, -1]
    acc = np.array([rhs(states[j], u[j], 0.0) for j in range(t.size)])[:, ndof:]
    lead = scenario.lead_steps
    names = ("seat", "body", "wheel") if seat else ("body", "wheel")
    out = {f"{n}_disp": states[lead:, i] for i, n in enumerate(names)}
    out["seat_acc"] = acc[lead:, 0]  # no direct feed from the road: continuous even with bt > 0
    if not seat:
        out["seat_disp"] = out["body_disp"]
    return out


BUMP = Scenario(road="bump:h=0.05,l=0.5", speed_kmh=40.0, duration_s=2.5, dt=0.001, lead_in_s=0.2)


@pytest.mark.parametrize("model,overrides", [
    (SEAT3, {}),
    (QC2, {}),
    (SEAT3, {"bt": 300.0}),
    (QC2, {"bt": 300.0, "b2": 900.0}),
])
def test_stepper_matches_solve_ivp_on_a_bump(model, overrides):
    sim = simulate(model, overrides, BUMP)
    ref = reference(model, overrides, BUMP)
    for name in ("seat_disp", "body_disp", "wheel_disp", "seat_acc"):
        y = sim.signals[name][0]
        peak = np.abs(ref[name]).max()
        assert peak > 1e-3, name  # the bump really moved it
        err = np.abs(y - ref[name]).max() / peak
        assert err < 1e-6, f"{model.name} {overrides} {name}: {err:.2e}"


def test_step_response_settles_to_the_road_height():
    h = 0.05
    sc = Scenario(road=f"step:h={h}", speed_kmh=40.0, duration_s=20.0, dt=0.002, lead_in_s=0.1)
    for model, over in ((SEAT3, {}), (SEAT3, {"bt": 200.0}), (QC2, {})):
        sim = simulate(model, over, sc)
        end = {k: v[0, -1] for k, v in sim.signals.items()}
        for k in ("seat_disp", "body_disp", "wheel_disp"):
            assert end[k] == pytest.approx(h, abs=1e-6 * h), k
        for k in ("seat_defl", "susp_defl", "tire_defl"):
            assert abs(end[k]) < 1e-6 * h, k
        assert abs(end["tire_force"]) < 1e-6 * h * over.get("kt", 190000.0)
        # it did move: the overshoot is real
        assert sim.signals["body_disp"][0].max() > 1.05 * h


def test_dc_gain_from_state_space_matches_statics():
    # at rest on a lifted road every mass is lifted by the same amount: -C A^-1 B0 + D0
    for model in (SEAT3, QC2):
        ss = model.matrices({"bt": 100.0})
        a, b0, c, d0 = ss.A[0], ss.B0[0], ss.C[0], ss.D0[0]
        dc = -c @ np.linalg.solve(a, b0) + d0
        gain = dict(zip(ss.outputs, dc))
        for k in ("seat_disp", "body_disp", "wheel_disp"):
            assert gain[k] == pytest.approx(1.0, abs=1e-12)
        for k in ("seat_vel", "body_vel", "wheel_vel", "seat_acc", "body_acc", "wheel_acc",
                  "seat_defl", "susp_defl", "tire_defl", "tire_force"):
            assert abs(gain[k]) < 1e-9, k


def test_batched_designs_equal_single_runs():
    sc = Scenario(road="iso8608:C", speed_kmh=60.0, duration_s=1.5, dt=0.001, lead_in_s=0.5, seed=4)
    designs = {"b2": np.array([600.0, 1550.0, 3000.0, 1200.0, 2000.0]),
               "k2": np.array([15000.0, 24000.0, 40000.0, 20000.0, 30000.0]),
               "bt": np.array([0.0, 0.0, 150.0, 0.0, 50.0]),
               # 4th design: no seat spring or damper -> defective A, the expm fallback path
               "k1": np.array([8550.0, 8550.0, 5000.0, 0.0, 12000.0]),
               "b1": np.array([850.0, 850.0, 400.0, 0.0, 1200.0])}
    batch = simulate(SEAT3, designs, sc)
    assert batch.n_designs == 5
    for i in range(5):
        one = simulate(SEAT3, {k: float(v[i]) for k, v in designs.items()}, sc)
        for name, y in one.signals.items():
            scale = max(np.abs(y).max(), 1e-30)
            assert np.abs(batch.signals[name][i] - y[0]).max() <= 1e-12 * scale, (i, name)


def test_designs_on_many_seeds_in_one_batch_are_the_runs_per_seed_bit_for_bit():
    """simulate_seeds (the validation's one batch): every design on every seed's own road,
    the numbers of one simulate per seed exactly (the same bytes in optimum.json)."""
    from dataclasses import replace

    from qcar.models.linear import simulate_seeds

    sc = Scenario(road="iso8608:C", speed_kmh=60.0, duration_s=1.0, dt=0.001, lead_in_s=0.5, seed=4)
    designs = {"b2": np.array([1550.0, 3000.0, 1200.0]), "bt": np.array([0.0, 150.0, 0.0]),
               # the 3rd design: no seat spring or damper, the expm fallback path
               "k1": np.array([8550.0, 5000.0, 0.0]), "b1": np.array([850.0, 400.0, 0.0])}
    seeds = [5, 9, 12]
    batch = simulate_seeds(SEAT3, designs, sc, seeds)
    assert batch.n_designs == 9 and batch.road.shape[0] == 9
    for i, seed in enumerate(seeds):
        one = simulate(SEAT3, designs, replace(sc, seed=seed))
        assert not np.array_equal(one.road, simulate(SEAT3, designs, sc).road)  # another road indeed
        for j in range(3):
            assert np.array_equal(batch.road[3 * i + j], one.road)
            assert batch.static_load[3 * i + j] == one.static_load[j]
            for name, y in one.signals.items():
                assert np.array_equal(batch.signals[name][3 * i + j], y[j]), (seed, j, name)


def test_defective_design_still_matches_solve_ivp():
    # k1 = b1 = 0: the seat is a free mass (double eigenvalue 0, no eigenbasis)
    over = {"k1": 0.0, "b1": 0.0}
    sim = simulate(SEAT3, over, BUMP)
    ref = reference(SEAT3, over, BUMP)
    for name in ("body_disp", "wheel_disp"):
        peak = np.abs(ref[name]).max()
        assert np.abs(sim.signals[name][0] - ref[name]).max() / peak < 1e-6, name
    assert np.abs(sim.signals["seat_disp"][0]).max() < 1e-12  # nothing holds the seat


def test_lead_in_removes_the_start_transient_on_a_random_road():
    # The car starts lifted with the road, lead_in_s before t = 0. If that start left
    # a transient, the record over 0..T would depend on the lead-in; it must not, once the
    # slowest mode (seat, decay 1.5 1/s) has died out.
    settled = simulate(SEAT3, None, Scenario(lead_in_s=30.0, seed=2))
    longer = simulate(SEAT3, None, Scenario(lead_in_s=6.0, seed=2))
    default = simulate(SEAT3, None, Scenario(seed=2))  # 5 s
    for name in ("seat_wacc", "seat_acc", "susp_defl", "tire_force"):
        ref = settled.signals[name][0]
        scale = np.sqrt(np.mean(ref ** 2))
        assert np.abs(longer.signals[name][0] - ref).max() < 2e-3 * scale, name
        # the default 5 s lead-in: the 4 s r.m.s. within 0.1 % of a settled start (a 2 s
        # lead-in, the earlier default, was 1.8 % off for this seed)
        got = np.sqrt(np.mean(default.signals[name][0] ** 2))
        assert got == pytest.approx(scale, rel=1e-3), name


def test_lead_in_of_the_weighted_rows_only_gives_the_same_bits():
    # propagate_from(start, whole): before `start` only the rows `whole` (the signals to be
    # weighted) are computed. Every value must be the all-rows stepper's, bit for bit, for the
    # modal path and the defective (matrix-exponential) fallback alike, including the time
    # block that straddles `start`.
    from qcar.models.linear import BLOCK, propagate, propagate_from

    sc = Scenario(road="iso8608:C", duration_s=1.0, dt=0.001, lead_in_s=0.7, seed=3)
    assert sc.lead_steps % BLOCK  # a block straddles the start
    designs = {"k2": np.array([15000.0, 24000.0, 40000.0, 30000.0]),
               "bt": np.array([0.0, 60.0, 0.0, 0.0]),
               "k1": np.array([8550.0, 0.0, 12000.0, 8550.0]),  # the 2nd: defective, dense path
               "b1": np.array([850.0, 0.0, 1200.0, 850.0])}
    signals = ("seat_acc", "susp_defl", "body_acc", "tire_force")
    ss = SEAT3.matrices(SEAT3.params(designs), signals)
    u = sc.road_samples()
    z0, v0 = sc.start_road()
    x0 = np.zeros((4, SEAT3.nstates))
    x0[:, :SEAT3.ndof], x0[:, SEAT3.ndof:] = z0, v0  # the simulator's start
    full = propagate(ss, u, sc.dt, x0)
    lead = sc.lead_steps
    tail, history = propagate_from(ss, u, sc.dt, x0, lead, (0, 2))
    assert tail.shape == (4, 4, u.size - lead) and history.shape == (4, 2, lead)
    assert np.array_equal(tail, full[:, :, lead:])
    assert np.array_equal(history, full[:, [0, 2], :lead])
    # and simulate() keeps the all-rows stepper's bits, the weighted signals included
    sim = simulate(SEAT3, designs, sc, signals)
    for i, name in enumerate(signals):
        assert np.array_equal(sim.signals[name], full[:, i, lead:]), name
    from qcar.models import weighting
    wk = weighting.apply(full[:, 0], sc.dt, "wk", lead * sc.dt)[:, lead:]
    assert np.array_equal(sim.signals["seat_wacc"], wk)
    # one weighted signal (no body_acc asked for): still the matrix product's bits (numpy computes
    # a one-row product as a matrix-vector one, whose last bits differ)
    one = simulate(SEAT3, designs, sc, ("seat_acc", "susp_defl"))
    assert np.array_equal(one.signals["seat_wacc"], wk)
    assert np.array_equal(one.signals["susp_defl"], full[:, 1, lead:])


def test_a_reused_workspace_gives_the_fresh_bits():
    # models.linear.Workspace: one caller's output buffers, reused batch after batch (the study's
    # workers keep one per thread). Batches of other sizes and designs in between must leave no
    # trace: every metric is the bits of a fresh evaluation.
    from qcar.models.linear import Workspace
    from qcar.models.metrics import evaluate

    sc = Scenario(duration_s=1.0, lead_in_s=0.6, seed=5)
    rng = np.random.default_rng(7)
    ws = Workspace()
    for n in (7, 3, 7, 1):
        p = {"b2": rng.uniform(800, 3100, n), "k2": rng.uniform(12000, 48000, n)}
        fresh = evaluate(SEAT3, p, sc)
        reused = evaluate(SEAT3, p, sc, workspace=ws)
        for k, v in fresh.items():
            assert np.array_equal(reused[k], v, equal_nan=True), (n, k)
    sim = simulate(SEAT3, p, sc, ("susp_defl",), workspace=ws)
    assert np.shares_memory(sim.signals["susp_defl"], ws.array("tail", (1,)))  # its buffer, not a copy
