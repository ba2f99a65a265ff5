"""Semi-active dampers (sky-hook, groundhook, hybrid) stepped exactly by the event-located stepper,
against an independent solve_ivp of the same clipped law written here from the equations of
motion (not from models/vehicle.py), on the same first-order-hold road."""
import numpy as np
import pytest
from qcar.models.nonlinear import simulate
from qcar.models.scenario import Scenario
from qcar.models.vehicle import QC2, SEAT3
from scipy.integrate import solve_ivp

P3 = {"mp": 78.0, "ms": 325.0, "mu": 45.0, "b1": 850.0, "k1": 8550.0, "k2": 24000.0, "kt": 190000.0,
      "bt": 0.0}


def _law_force(c_sky, c_ground, c_min, c_max, v2, v3):
    """The clipped law as its definition reads: the desired force, clipped to the forces a damper
    of c in [c_min, c_max] can give at this relative velocity."""
    v = v2 - v3
    want = c_sky * v2 - c_ground * v3
    return min(max(want, min(c_min * v, c_max * v)), max(c_min * v, c_max * v))


def _reference(scenario, gains, seat=True):
    """States at every sample by solve_ivp (DOP853, rtol 1e-11), interval by interval with the
    road held linear over each interval (first-order hold), from the car lifted with the road."""
    p = P3
    u = scenario.road_samples()
    h = scenario.dt
    z0, v0 = scenario.start_road()

    def rhs(t, y, xr0, slope, t0):
        xr, vr = xr0 + slope * (t - t0), slope
        if seat:
            x1, x2, x3, v1, v2, v3 = y
        else:
            x2, x3, v2, v3 = y
        fd = _law_force(*gains, v2, v3)
        fs = p["k2"] * (x2 - x3) + fd
        ft = p["kt"] * (x3 - xr) + p["bt"] * (v3 - vr)
        if not seat:
            return [v2, v3, -fs / p["ms"], (fs - ft) / p["mu"]]
        fseat = p["k1"] * (x1 - x2) + p["b1"] * (v1 - v2)
        return [v1, v2, v3, -fseat / p["mp"], (fseat - fs) / p["ms"], (fs - ft) / p["mu"]]

    n = 3 if seat else 2
    y = np.array([z0] * n + [v0] * n, float)
    out = [y]
    for k in range(u.size - 1):
        slope = (u[k + 1] - u[k]) / h
        sol = solve_ivp(rhs, (k * h, (k + 1) * h), y, method="DOP853", rtol=1e-11, atol=1e-14,
                        args=(u[k], slope, k * h))
        y = sol.y[:, -1]
        out.append(y)
    return np.array(out)[scenario.lead_steps:]


@pytest.mark.parametrize("law,gains,kernel", [
    ("skyhook:c_sky=2500,c_min=300,c_max=4000", (2500.0, 0.0, 300.0, 4000.0), False),
    ("skyhook:c_sky=2500,c_min=300,c_max=4000", (2500.0, 0.0, 300.0, 4000.0), True),
    ("hybrid:c_sky=3000,c_ground=1500,c_min=0,c_max=2500", (3000.0, 1500.0, 0.0, 2500.0), False),
])
def test_semi_active_matches_an_independent_solve_ivp(law, gains, kernel, monkeypatch):
    from qcar.models import nonlinear

    if kernel:
        pytest.importorskip("numba")
    monkeypatch.setattr(nonlinear, "USE_KERNEL", kernel)  # the compiled loop and the NumPy one
    sc = Scenario(road="iso8608:D", duration_s=0.6, lead_in_s=0.2)
    sim = simulate(SEAT3, {}, sc, control=law)
    ref = _reference(sc, gains)
    assert sim.counts["events"] > 20  # the law switches often: the events are what is tested
    for j, name in enumerate(("seat_disp", "body_disp", "wheel_disp", "seat_vel", "body_vel", "wheel_vel")):
        a, b = sim.signals[name][0], ref[:, j]
        assert abs(np.abs(a).max() - np.abs(b).max()) <= 1e-6 * np.abs(b).max(), name
        ra, rb = np.sqrt(np.mean(a ** 2)), np.sqrt(np.mean(b ** 2))
        assert abs(ra - rb) <= 1e-6 * rb, name
        assert np.abs(a - b).max() <= 1e-6 * np.abs(b).max(), name
    # the reported force is the law's force of the states
    f = [_law_force(*gains, v2, v3) for v2, v3 in zip(ref[:, 4], ref[:, 5])]
    assert np.abs(sim.signals["damper_force"][0] - f).max() <= 1e-6 * np.abs(f).max()


def test_groundhook_on_the_two_mass_car_matches_solve_ivp_over_a_bump():
    sc = Scenario(road="bump:h=0.03,l=0.5", duration_s=0.5, lead_in_s=0.05)
    sim = simulate(QC2, {"ms": 325.0, "mu": 45.0, "k2": 24000.0, "kt": 190000.0}, sc,
                   control="groundhook:c_ground=2000,c_min=200,c_max=3000")
    ref = _reference(sc, (0.0, 2000.0, 200.0, 3000.0), seat=False)
    for j, name in enumerate(("body_disp", "wheel_disp", "body_vel", "wheel_vel")):
        a, b = sim.signals[name][0], ref[:, j]
        assert np.abs(a - b).max() <= 1e-6 * np.abs(b).max(), name


@pytest.mark.parametrize("law", ["skyhook", "groundhook:c_ground=4000", "hybrid:c_min=0"])
def test_a_semi_active_damper_only_dissipates(law):
    sim = simulate(SEAT3, {}, Scenario(duration_s=2.0, lead_in_s=1.0), control=law)
    f = sim.signals["damper_force"][0]
    v = sim.signals["body_vel"][0] - sim.signals["wheel_vel"][0]
    assert np.all(f * v >= 0)  # quadrants I and III of force against relative velocity
    assert np.any(f * v > 0)
    c = sim.signals["damper_c"][0]
    assert c.min() >= 300.0 * (law != "hybrid:c_min=0") and c.max() <= 4000.0
    moving = np.abs(v) > 1e-9
    assert np.allclose(f[moving], (c * v)[moving], rtol=1e-12, atol=1e-9)


def test_the_clip_is_exact_between_its_bounds():
    """c_min = c_max makes the law a passive damper of that rate: the linear car's own numbers."""
    sc = Scenario(duration_s=1.0, lead_in_s=0.5)
    semi = simulate(SEAT3, {}, sc, control="skyhook:c_sky=5000,c_min=1550,c_max=1550")
    lin = simulate(SEAT3, {"b2": 1550.0}, sc)
    for name in ("seat_acc", "susp_defl", "tire_force"):
        assert np.allclose(semi.signals[name][0], lin.signals[name][0], rtol=0,
                           atol=1e-9 * np.abs(lin.signals[name][0]).max())
