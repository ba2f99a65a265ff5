"""The nonlinear quarter car's event-located exact stepper (models/nonlinear.py).

The reference is written here from the equations as the issue states them, apart from the
model code: scipy's LSODA (rtol 1e-11) on the same first-order-hold road, integrated interval
by interval wherever the road's slope changes, with the element laws as plain if-statements.
"""
import numpy as np
import pytest
from qcar.models import QC2, SEAT3, Scenario, simulate
from qcar.models import nonlinear as nl
from qcar.models.parameters import ParameterError
from scipy.integrate import solve_ivp

G = 9.80665
TOL = 1e-6


def _scenario(h=0.02, dt=0.001, duration=1.0):
    return Scenario(road=f"bump:h={h},l=0.5", speed_kmh=40.0, duration_s=duration, lead_in_s=0.1, dt=dt)


# ---- the independent reference -------------------------------------------------------------

def _table(P, v):
    """The measured damper force minus the gas offset, scaled (linear between points, extrapolated)."""
    vs, fs = np.asarray(P["damper_curve"], float).T
    j = min(max(int(np.searchsorted(vs, v)) - 1, 0), len(vs) - 2)
    f = fs[j] + (fs[j + 1] - fs[j]) / (vs[j + 1] - vs[j]) * (v - vs[j]) - P.get("curve_offset", 0.0)
    return f * (P.get("curve_rebound_scale", 1.0) if v > 0 else P.get("curve_compression_scale", 1.0))


def _laws(P, seat, y, xr, vr):
    """Element forces and accelerations of the car with state y (seat car: 6 states, else 4)."""
    if seat:
        x1, x2, x3, v1, v2, v3 = y
        mp = P["mp"]
        W = (P["mp"] + P["ms"] + P["mu"]) * G
        sv = v1 - v2
        b1 = P.get("b1_rebound", P["b1"]) if sv > 0 else P["b1"]
        f_seat = P["k1"] * (x1 - x2) + b1 * sv
    else:
        x2, x3, v2, v3 = y
        W = (P["ms"] + P["mu"]) * G
        f_seat = 0.0
    d, dv = x2 - x3, v2 - v3
    if "damper_curve" in P:
        damper = _table(P, dv)
    else:
        damper = (P.get("b2_rebound", P["b2"]) if dv > 0 else P["b2"]) * dv
    stop = 0.0
    if "stop_gap_rebound" in P and d > P["stop_gap_rebound"]:
        stop = P["stop_k"] * (d - P["stop_gap_rebound"])
    if "stop_gap_compression" in P and d < -P["stop_gap_compression"]:
        stop = P["stop_k"] * (d + P["stop_gap_compression"])
    spring = P["k2"] * d
    f_susp = spring + damper + stop
    f_tire = P["kt"] * (x3 - xr) + P["bt"] * (v3 - vr)
    contact = 1.0
    if P.get("tire_lift_off") and f_tire > W:
        f_tire, contact = W, 0.0
    a3 = (f_susp - f_tire) / P["mu"]
    if seat:
        acc = [-f_seat / mp, (f_seat - f_susp) / P["ms"], a3]
    else:
        acc = [-f_susp / P["ms"], a3]
    return acc, dict(damper=damper, spring=spring, stop=stop, tire=f_tire, contact=contact, W=W)


def reference(model, P, sc):
    """States and signals at the samples, by LSODA on the FOH road (the issue's equations)."""
    seat = model is SEAT3
    P = {**model.nominal, **P}
    u = sc.road_samples()
    h = sc.dt
    t = h * np.arange(u.size)
    slope = np.diff(u) / h
    nq = 3 if seat else 2
    y = np.zeros(2 * nq)
    y[:nq], y[nq:] = sc.start_road()
    ys = [y.copy()]
    k = 0
    while k < slope.size:  # one integration per run of equal slopes (the road is linear there)
        e = k
        while e + 1 < slope.size and slope[e + 1] == slope[k]:
            e += 1
        u0, s, ta = u[k], slope[k], t[k]

        def f(tt, yy, u0=u0, s=s, ta=ta):
            acc, _ = _laws(P, seat, yy, u0 + s * (tt - ta), s)
            return np.concatenate([yy[nq:], acc])

        sol = solve_ivp(f, (t[k], t[e + 1]), y, method="LSODA", rtol=1e-11, atol=1e-14,
                        t_eval=t[k + 1:e + 2], max_step=h)
        assert sol.success, sol.message
        ys.extend(sol.y.T)
        y = sol.y[:, -1].copy()
        k = e + 1
    ys = np.array(ys)
    vr = np.gradient(u, h)  # the outputs' road velocity, as the linear stepper's
    out = {k: [] for k in ("seat_acc", "body_acc", "wheel_acc", "damper_force", "spring_force",
                           "stop_force", "tire_force", "tire_contact")}
    for yy, xr, v in zip(ys, u, vr):
        acc, f = _laws(P, seat, yy, xr, v)
        if seat:
            out["seat_acc"].append(acc[0])
        out["body_acc"].append(acc[-2])
        out["wheel_acc"].append(acc[-1])
        out["damper_force"].append(f["damper"])
        out["spring_force"].append(f["spring"])
        out["stop_force"].append(f["stop"])
        out["tire_force"].append(f["tire"])
        out["tire_contact"].append(f["contact"])
    sig = {k: np.array(v) for k, v in out.items() if v}
    q, v = ys[:, :nq], ys[:, nq:]
    body, wheel = (0, 1) if not seat else (1, 2)
    sig.update(body_disp=q[:, body], body_vel=v[:, body], wheel_disp=q[:, wheel], wheel_vel=v[:, wheel],
               susp_defl=q[:, body] - q[:, wheel], tire_defl=q[:, wheel] - u)
    if seat:
        sig.update(seat_disp=q[:, 0], seat_vel=v[:, 0], seat_defl=q[:, 0] - q[:, 1])
    if "arm_length" in P:
        L, d = P["arm_length"], sig["susp_defl"]
        dv, da = sig["body_vel"] - sig["wheel_vel"], sig["body_acc"] - sig["wheel_acc"]
        sig["arm_angle"] = np.arcsin(d / L)
        sig["arm_rate"] = dv / np.sqrt(L ** 2 - d ** 2)
        sig["arm_acc"] = da / np.sqrt(L ** 2 - d ** 2) + dv ** 2 * d / (L ** 2 - d ** 2) ** 1.5
    lead = sc.lead_steps
    return {k: val[lead:] for k, val in sig.items()}, W_of(P, seat)


def W_of(P, seat):
    return ((P["mp"] if seat else 0.0) + P["ms"] + P["mu"]) * G


def _compare(sim, ref):
    """Worst relative error of every peak and r.m.s. (against the reference's)."""
    worst = {}
    for name, r in ref.items():
        y = sim.signals[name][0]
        for what, fn in (("max", lambda a: np.abs(a).max()), ("rms", lambda a: np.sqrt(np.mean(a ** 2)))):
            a, b = fn(y), fn(r)
            if b == 0:
                assert a <= 1e-12, (name, what, a)
                continue
            worst[f"{name}_{what}"] = abs(a - b) / b
    return worst


CURVE = {"damper_curve": [(-1.0, -1350.0), (-0.25, -450.0), (-0.05, 0.0), (0.0, 150.0), (0.05, 400.0),
                          (0.25, 1050.0), (1.0, 2650.0)],
         "curve_offset": 150.0, "curve_rebound_scale": 1.2, "curve_compression_scale": 0.9}
DUAL = {"b2": 1000.0, "b2_rebound": 3000.0, "b1": 500.0, "b1_rebound": 1500.0}
STOPS = {"stop_gap_compression": 0.01, "stop_gap_rebound": 0.01, "stop_k": 2e5}
LIFT = {"tire_lift_off": 1, "k2": 1.2e5, "b2": 3000.0}
CASES = {
    "dual_rate": (SEAT3, DUAL, 0.02),
    "dual_rate_bt": (SEAT3, {**DUAL, "bt": 300.0}, 0.02),
    "curve": (SEAT3, CURVE, 0.02),
    "stops": (SEAT3, STOPS, 0.02),
    # a stop so stiff (omega h = 3.3) that its Taylor series is summed over halved widths
    "stiff_stop": (SEAT3, {**STOPS, "stop_k": 5e8}, 0.02),
    "lift_off": (SEAT3, LIFT, 0.05),
    "lift_off_bt": (SEAT3, {**LIFT, "bt": 300.0}, 0.05),
    "arm": (SEAT3, {"b2_rebound": 2500.0, "arm_length": 0.35}, 0.02),
    "all": (SEAT3, {**CURVE, "b1": 500.0, "b1_rebound": 1500.0, **STOPS, **LIFT, "b2": 3000.0,
                    "arm_length": 0.35}, 0.05),
    "qc2_all": (QC2, {**STOPS, **LIFT, **DUAL}, 0.05),
}


try:
    import numba  # noqa: F401

    STEPPERS = ["kernel", "numpy"]
except ImportError:
    STEPPERS = ["numpy"]


@pytest.fixture(params=STEPPERS)
def stepper(request, monkeypatch):
    """Both steppers: the compiled kernel (with numba) and the NumPy one."""
    monkeypatch.setattr(nl, "USE_KERNEL", request.param == "kernel")
    return request.param


@pytest.mark.parametrize("case", list(CASES))
def test_against_an_independent_integrator(case, stepper):
    model, P, bump = CASES[case]
    P = {k: v for k, v in P.items() if v is not None and (model is SEAT3 or not k.startswith("b1"))}
    sc = _scenario(bump)
    sim = nl.simulate(model, P, sc)
    ref, W = reference(model, P, sc)
    worst = _compare(sim, ref)
    top = max(worst, key=worst.get)
    print(f"{case} ({stepper}): worst {top} {worst[top]:.2e}, events {sim.counts['events']}")
    assert worst[top] < TOL, (top, worst[top])
    assert sim.counts["events"] > 0


def test_each_element_acts(stepper):
    sim = nl.simulate(SEAT3, STOPS, _scenario(0.02))
    assert sim.counts["stops"]["hits"][0] >= 1 and sim.counts["stops"]["time_s"][0] > 0
    assert np.abs(sim.signals["stop_force"]).max() > 0
    sim = nl.simulate(SEAT3, LIFT, _scenario(0.05))
    assert sim.counts["tire"]["lift_offs"][0] >= 1 and sim.counts["tire"]["airborne_s"][0] > 0
    contact = sim.static_load[0] - sim.signals["tire_force"][0]
    assert contact.min() >= -1e-9 * sim.static_load[0]  # the road never pulls the wheel down
    assert (sim.signals["tire_contact"][0] == 0).any()
    # the same car without lift-off pulls the wheel down: a negative contact force
    lin = simulate(SEAT3, {"k2": LIFT["k2"], "b2": LIFT["b2"]}, _scenario(0.05))
    assert (lin.static_load[0] - lin.signals["tire_force"][0]).min() < 0


def test_linear_limit_is_todays_stepper(stepper):
    """b2_rebound = b2, b1_rebound = b1 (no stop, no lift-off) is today's linear car to 1e-12."""
    sc = Scenario(duration_s=1.0)  # the default random road
    p = {"b2": np.array([1550.0, 3000.0]), "k2": np.array([24000.0, 40000.0]), "bt": 100.0}
    lin = simulate(SEAT3, p, sc)
    non = nl.simulate(SEAT3, {**p, "b2_rebound": p["b2"], "b1_rebound": 850.0}, sc)
    assert non.counts["events"] > 0  # the event stepper ran (the regions are all alike)
    worst = 0.0
    for name, y in lin.signals.items():
        err = np.abs(non.signals[name] - y).max() / np.abs(y).max()
        assert err < 1e-12, (name, err)
        worst = max(worst, err)
    print(f"linear limit ({stepper}): {worst:.1e}")


def test_a_linear_car_is_handed_to_todays_stepper_unchanged():
    sc = Scenario(duration_s=0.5)
    a = simulate(SEAT3, {"b2": 2000.0}, sc)
    for p in ({"b2": 2000.0}, {"b2": 2000.0, "tire_lift_off": 0}):  # lift-off 0 is the default
        b = nl.simulate(SEAT3, p, sc)
        assert type(b) is type(a)
        for name in a.signals:
            assert np.array_equal(a.signals[name], b.signals[name])


def test_vectorised_designs_match_one_at_a_time(stepper):
    sc = _scenario(0.05)
    p = {"b2": np.array([1000.0, 3000.0, 3000.0]), "b2_rebound": np.array([3000.0, 3000.0, 1200.0]),
         "k2": np.array([24000.0, 1.2e5, 1.2e5]), "tire_lift_off": 1, **{k: STOPS[k] for k in STOPS}}
    many = nl.simulate(SEAT3, p, sc)
    for i in range(3):
        one = nl.simulate(SEAT3, {k: (v[i] if np.ndim(v) else v) for k, v in p.items()}, sc)
        for name, y in one.signals.items():
            assert np.allclose(many.signals[name][i], y[0], rtol=0, atol=1e-12 * max(np.abs(y).max(), 1e-30))
        assert many.counts["tire"]["lift_offs"][i] == one.counts["tire"]["lift_offs"][0]


def _energy(P, sim, sc):
    """Stored energy at the samples, dissipated and input work by trapezoids (bt = 0)."""
    s = sim.signals
    P = {**SEAT3.nominal, **P}
    W = sim.static_load[0]
    sd, d, dlt = s["seat_defl"][0], s["susp_defl"][0], s["tire_defl"][0]
    ks = P.get("stop_k", 0.0)
    over = (np.maximum(d - P.get("stop_gap_rebound", np.inf), 0)
            + np.minimum(d + P.get("stop_gap_compression", np.inf), 0))
    tire = 0.5 * P["kt"] * dlt ** 2
    if P.get("tire_lift_off"):  # the capped tyre force's potential: linear beyond the cap
        tire = np.where(P["kt"] * dlt > W, W ** 2 / (2 * P["kt"]) + W * (dlt - W / P["kt"]), tire)
    kinetic = (P["mp"] * s["seat_vel"][0] ** 2 + P["ms"] * s["body_vel"][0] ** 2
               + P["mu"] * s["wheel_vel"][0] ** 2)
    stored = (0.5 * kinetic + 0.5 * P["k1"] * sd ** 2 + 0.5 * P["k2"] * d ** 2 + 0.5 * ks * over ** 2 + tire)
    sv = s["seat_vel"][0] - s["body_vel"][0]
    dv = s["body_vel"][0] - s["wheel_vel"][0]
    b1 = np.where(sv > 0, P.get("b1_rebound", P["b1"]), P["b1"])
    p_diss = b1 * sv ** 2 + s["damper_force"][0] * dv
    # its rate (dual-rate dampers: d/dt b v^2 = 2 b v v'), for the trapezoids' end corrections
    sa = s["seat_acc"][0] - s["body_acc"][0]
    da = s["body_acc"][0] - s["wheel_acc"][0]
    p_rate = 2 * b1 * sv * sa + 2 * s["damper_force"][0] * da
    slope = np.diff(sim.road) / sc.dt  # the FOH road's velocity, constant over each step
    f = s["tire_force"][0]
    on = s["tire_contact"][0]
    h = sc.dt
    # the tyre force's rate over each step: kt (x3' - xr') in contact, 0 airborne
    f_rate0 = on[:-1] * P["kt"] * (s["wheel_vel"][0][:-1] - slope)
    f_rate1 = on[1:] * P["kt"] * (s["wheel_vel"][0][1:] - slope)
    # trapezoids with the Euler-Maclaurin end correction: O(h^4)
    work_in = -np.sum(slope * (0.5 * h * (f[1:] + f[:-1]) - h ** 2 / 12 * (f_rate1 - f_rate0)))
    dissipated = np.sum(0.5 * h * (p_diss[1:] + p_diss[:-1]) - h ** 2 / 12 * np.diff(p_rate))
    return stored, p_diss, dissipated, work_in


def test_dual_rate_dampers_never_add_energy_and_the_balance_closes(stepper):
    P = {**DUAL, **STOPS, "tire_lift_off": 1, "k2": 6e4}
    sc = _scenario(0.05, dt=2e-5, duration=0.4)
    sim = nl.simulate(SEAT3, P, sc)
    stored, p_diss, dissipated, work_in = _energy(P, sim, sc)
    assert sim.counts["stops"]["hits"][0] >= 1 and sim.counts["tire"]["lift_offs"][0] >= 1
    assert p_diss.min() >= -1e-9 * p_diss.max()  # every damper takes power, at every instant
    assert dissipated > 0
    balance = stored[-1] - stored[0] + dissipated - work_in
    print(f"energy balance {balance / work_in:.2e} of the input work {work_in:.4g} J")
    assert abs(balance) < 1e-6 * abs(work_in), balance / work_in


def test_bad_nonlinear_parameters_are_usage_errors():
    sc = Scenario(duration_s=0.5)
    bad = [{"stop_gap_rebound": 0.01}, {"b2_rebound": -1.0}, {"tire_lift_off": 2},
           {"damper_curve": [(0.0, 0.0), (1.0, -5.0)]}, {"damper_curve": [(0.0, 0.0), (0.0, 5.0)]},
           {"damper_curve": [(-1.0, 10.0), (1.0, 30.0)]},  # 20 N at 0 m/s, no offset
           {"damper_curve": [(-1.0, -1.0), (1.0, 1.0)], "b2_rebound": 2000.0},
           {"curve_offset": 5.0}, {"arm_length": 0.0}, {"stop_k": float("nan")}]
    for p in bad:
        with pytest.raises(ParameterError):
            nl.simulate(SEAT3, p, sc)
    with pytest.raises(ParameterError, match="b1_rebound"):
        nl.simulate(QC2, {"b1_rebound": 900.0}, sc)


def test_the_force_laws_are_one_definition_that_casadi_evaluates_smoothed():
    """The stepper's regions and a CasADi right-hand side come from the same functions: with a
    smoothed step of the same switch values, CasADi's rhs equals the region's affine rhs away from
    the switching surfaces."""
    ca = pytest.importorskip("casadi")
    P = SEAT3.params({"b2": 1000.0})
    P.update(nl.split_params(SEAT3, {**CURVE, "b1_rebound": 1500.0, **STOPS, "tire_lift_off": 1})[1])
    x = ca.SX.sym("x", 6)
    xr, vr = ca.SX.sym("xr"), ca.SX.sym("vr")
    xs = [x[i] for i in range(6)]
    sw = SEAT3.switch_values(P, xs, xr, vr)
    on = {k: 0.5 * (1 + ca.tanh(s / 1e-9)) for k, s in sw.items()}
    f = ca.Function("f", [x, xr, vr], [ca.vertcat(*SEAT3.rhs(P, xs, xr, vr, on))])
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = rng.normal(scale=[0.01, 0.01, 0.01, 0.3, 0.3, 0.3])
        state[1] += rng.choice([-0.02, 0.0, 0.02])  # into either stop, or neither
        road = rng.normal(scale=0.005)
        sv = SEAT3.switch_values(P, list(state), road, 0.0)
        region = {k: float(v > 0) for k, v in sv.items()}
        exact = SEAT3.rhs(P, list(state), road, 0.0, region)
        smooth = np.array(f(state, road, 0.0)).ravel()
        assert np.allclose(smooth, exact, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("road", ["random", "coarse"])
def test_random_road_and_coarse_steps(road, stepper):
    """The default random road (a new FOH slope every sample, dozens of damper reversals), and
    10 ms steps on the bump, where one step holds several events."""
    if road == "random":
        model, P, sc = SEAT3, DUAL, Scenario(duration_s=1.0, lead_in_s=0.5)
    else:
        model, P, bump = CASES["all"]
        sc = _scenario(bump, dt=0.01)
    sim = nl.simulate(model, P, sc)
    ref, _ = reference(model, P, sc)
    worst = _compare(sim, ref)
    top = max(worst, key=worst.get)
    print(f"{road} ({stepper}): worst {top} {worst[top]:.2e}, events {sim.counts['events']}")
    assert worst[top] < TOL, (top, worst[top])
