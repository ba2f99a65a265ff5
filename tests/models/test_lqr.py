"""The active LQR suspension (models.lqr): its gain against python-control, its stationary values
against a long exact simulation, its limit as the force weight grows, and the invariant point."""
import math

import numpy as np
import pytest
from qcar.models import control, lqr, stationary
from qcar.models.comfort import rms
from qcar.models.nonlinear import simulate
from qcar.models.scenario import Scenario
from qcar.models.vehicle import QC2, SEAT3

LAW = control.parse("lqr:w_susp=1000,w_tire=1,w_force=1e-6")


@pytest.mark.parametrize("model", [SEAT3, QC2])
def test_gain_matches_python_control_lqr(model):
    ct = pytest.importorskip("control")
    plant, q, r, n = lqr.cost_matrices(model, model.params({}), lqr.weights_of(LAW))
    a, bd = plant[0], plant[5]
    k_ref, _, _ = ct.lqr(a, bd[:, None], q, r, n)
    got = lqr.design(model, model.params({}), LAW)
    k_ref = np.asarray(k_ref)[0]
    assert np.abs(got.gain - k_ref).max() <= 1e-8 * np.abs(k_ref).max()
    assert len(got.state_names) == got.gain.size == model.nstates + 8
    # the closed loop is stable
    assert np.linalg.eigvals(got.closed_loop[0]).real.max() < 0


def test_the_force_drives_the_filter_where_the_occupant_feels_it_directly():
    """On the 2-DOF car the occupant rides the body, whose acceleration d moves directly: d drives
    the Wk filter's states; on the seat car it reaches the seat through the seat's spring only.
    Wk has no direct feed, so a_w itself never feeds d through (the cost's N is 0)."""
    for model, feels in ((QC2, True), (SEAT3, False)):
        plant, _, _, n = lqr.cost_matrices(model, model.params({}), (1e3, 1.0, 1e-6))
        bd = plant[5]
        assert (np.abs(bd[model.nstates:]).max() > 0) == feels
        assert np.abs(n).max() == 0


def test_an_expensive_force_tends_to_the_passive_car():
    road, speed = "C", 40 / 3.6
    passive = stationary.stationary_rms(SEAT3, {}, road, speed)
    prev = None
    for w in (1e-5, 1e-3, 1e1):
        st = lqr.design(SEAT3, SEAT3.params({}), LAW.replace(w_force=w)).stationary(road, speed)
        gap = abs(st["seat_wrms"] / float(passive["seat_wrms"][0]) - 1)
        assert prev is None or gap < prev
        prev = gap
    assert gap < 1e-5 and st["force_rms"] < 1e-2
    assert abs(st["susp_defl_rms"] / float(passive["susp_defl_rms"][0]) - 1) < 1e-4


@pytest.mark.parametrize("weights", ["lqr", "lqr:w_susp=0,w_tire=0,w_force=1e-7",
                                     "lqr:w_tire=50,w_force=1e-5"])
def test_the_invariant_point_no_force_moves_the_body_at_wheel_hop(weights):
    """bt = 0, 2-DOF car: ms x2'' + mu x3'' = -kt (x3 - xr), so at w^2 = kt/mu the body acceleration
    per road height is kt/ms whatever acts between body and wheel."""
    p = QC2.params({})
    des = lqr.design(QC2, p, control.parse(weights))
    a, b, c, d = des.closed_loop
    row = des.outputs.index("body_acc")

    def h(f):  # body acceleration / road height; the input is road velocity
        s = 2j * math.pi * f
        return (c[row] @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d[row]) * s

    f_w = math.sqrt(p["kt"] / p["mu"]) / (2 * math.pi)
    assert abs(abs(h(f_w)) - p["kt"] / p["ms"]) <= 1e-9 * p["kt"] / p["ms"]
    passive = QC2.matrices(p, ("body_acc",))
    s = 2j * math.pi * 1.0
    h_pass = (passive.C[0, 0] @ np.linalg.solve(s * np.eye(4) - passive.A[0],
                                                passive.B0[0] + s * passive.B1[0]) + passive.D0[0, 0])
    assert abs(abs(h(1.0)) / abs(h_pass) - 1) > 0.05  # elsewhere the control does change it


def test_lyapunov_matches_one_road_period_of_the_exact_simulation():
    road = "iso8608:C,dn=0.004"
    speed = 40.0
    period = 1 / 0.004 / (speed / 3.6)
    sc = Scenario(road=road, speed_kmh=speed, duration_s=round(period, 3), lead_in_s=3.0, dt=0.002)
    sim = simulate(SEAT3, {}, sc, control=LAW)
    st = sim.lqr[0].stationary("C", speed / 3.6)
    got = float(rms(sim.signals["seat_wacc"][0], sc.dt))
    assert abs(got / st["seat_wrms"] - 1) < 0.01
    # the force follows the wheel, whose response runs past the road's band (2.83 cycles/m, 31 Hz
    # here) that the Lyapunov equation's white road velocity does not stop at: 4.4 % less
    force = float(rms(sim.signals["actuator_force"][0], sc.dt))
    assert 0 < 1 - force / st["force_rms"] < 0.06


def test_a_saturated_law_holds_its_limit_and_counts_it():
    from qcar.models.metrics import control_document

    sc = Scenario(duration_s=1.0, lead_in_s=0.5)
    free = simulate(SEAT3, {}, sc, control=LAW)
    peak = np.abs(free.signals["actuator_force"][0]).max()
    sat = simulate(SEAT3, {}, sc, control=LAW.replace(force_max=0.5 * peak))
    f = sat.signals["actuator_force"][0]
    assert np.abs(f).max() <= 0.5 * peak * (1 + 1e-12)
    doc = control_document(sat)
    assert 0 < doc["saturation_fraction"] < 1 and doc["stationary"]["unsaturated"] is True
    assert doc["saturation_fraction"] == pytest.approx(np.mean(np.abs(f) >= 0.5 * peak * (1 - 1e-9)))
    # power and energy: P = -d v, its integrals by the trapezoidal rule
    v = sat.signals["body_vel"][0] - sat.signals["wheel_vel"][0]
    p = -f * v
    assert doc["energy_net_J"] == pytest.approx(np.sum((p[1:] + p[:-1]) / 2) * sc.dt, rel=1e-12)
    assert doc["energy_supplied_J"] >= max(doc["energy_net_J"], 0)
    assert doc["force_peak"] == pytest.approx(0.5 * peak)


def test_the_saturated_law_matches_an_independent_solve_ivp():
    """The same saturated feedback integrated by solve_ivp on the plant's own matrices (the
    closed loop written as x' = A x + B_road w + B_force sat(-K x), relative coordinates)."""
    from scipy.integrate import solve_ivp

    sc = Scenario(road="bump:h=0.05,l=0.5", duration_s=0.5, lead_in_s=0.05)
    fmax = 400.0
    sim = simulate(QC2, {}, sc, control=LAW.replace(force_max=fmax))
    des = sim.lqr[0]
    u = sc.road_samples()
    h = sc.dt
    z = np.zeros(des.gain.size)  # at rest relative to the road, which is flat before the bump
    out = [z]
    for k in range(u.size - 1):
        w = (u[k + 1] - u[k]) / h

        def rhs(t, y, w=w):
            return des.a @ y + des.b_road * w + des.b_force * np.clip(-des.gain @ y, -fmax, fmax)

        z = solve_ivp(rhs, (0, h), z, method="DOP853", rtol=1e-11, atol=1e-14).y[:, -1]
        out.append(z)
    ref = np.array(out)[sc.lead_steps:]
    susp = sim.signals["susp_defl"][0]
    assert np.abs(susp - (ref[:, 0] - ref[:, 1])).max() <= 1e-6 * np.abs(susp).max()
    fref = np.clip(-ref @ des.gain, -fmax, fmax)
    assert np.abs(sim.signals["actuator_force"][0] - fref).max() <= 1e-6 * fmax
    assert np.mean(np.abs(fref) >= fmax * (1 - 1e-9)) > 0.01  # it saturates


def test_weights_without_a_stabilising_gain_are_a_usage_error(cli, tmp_path):
    code, _, err = cli("simulate", "--control", "lqr:w_force=1e-300", "--out", tmp_path / "o")
    assert code == 2 and "no stabilising solution" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
