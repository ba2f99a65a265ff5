"""The user's alternative to ``qcar optimize``: SLSQP over ``scipy.signal.lsim``.

What a vehicle-dynamics engineer writes in ten minutes without qcar: the
quarter car with seat as a state-space model typed in by hand, the ISO 2631-1
Wk weighting as one analog transfer function (the standard's formulas
multiplied out), discretised with the bilinear transform and applied with
``lfilter``, and ``scipy.optimize.minimize(method="SLSQP")`` with
finite-difference gradients, the peak limits written as ``limit - max|s| >= 0``
and every function simulating on its own. It uses qcar only for the road
samples, so that both solve the same problem (class C, 40 km/h, 4 s after a
5 s lead-in, seed 1, 1 ms).

Run: ``python benchmarks/user_slsqp_lsim.py`` prints one JSON line:
wall time, iterations, simulations, the design and its own objective, and the
design's objective re-simulated by qcar (``qcar_wrms``), so that the optimum
can be compared with qcar's on qcar's exact simulator.
"""
from __future__ import annotations

import json
import time

import numpy as np
from scipy import optimize, signal

MP, MS, MU, KT = 78.0, 325.0, 45.0, 190000.0
NOMINAL = np.array([850.0, 1550.0, 8550.0, 24000.0])  # b1, b2, k1, k2
G = 9.80665
DT, LEAD, T = 1e-3, 5.0, 4.0


def road():
    """Road heights (m) from t = -5 s to 4 s, the same samples qcar uses."""
    from qcar.models import Scenario

    return Scenario().road_samples()


def wk_filter(fs):
    """ISO 2631-1 Wk as an analog transfer function, discretised (bilinear)."""
    w = lambda f: 2 * np.pi * f  # noqa: E731
    q1 = 1 / np.sqrt(2)
    hh = ([1, 0, 0], [1, w(0.4) / q1, w(0.4) ** 2])
    hl = ([w(100) ** 2], [1, w(100) / q1, w(100) ** 2])
    ht = ([w(12.5) ** 2 / w(12.5), w(12.5) ** 2], [1, w(12.5) / 0.63, w(12.5) ** 2])
    hs = ([1, w(2.37) / 0.91, w(2.37) ** 2], [1, w(3.35) / 0.91, w(3.35) ** 2])
    num, den = [1.0], [1.0]
    for n, d in (hh, hl, ht, hs):
        num, den = np.polymul(num, n), np.polymul(den, d)
    return signal.bilinear(num, den, fs)


BZ, AZ = wk_filter(1 / DT)
XR = road()
TT = DT * np.arange(XR.size)
LEAD_N = int(round(LEAD / DT))
COUNT = {"sims": 0}


def simulate(x):
    """Seat acceleration, seat deflection, suspension deflection, tyre force."""
    b1, b2, k1, k2 = x
    a = np.array([
        [0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 1],
        [-k1 / MP, k1 / MP, 0, -b1 / MP, b1 / MP, 0],
        [k1 / MS, -(k1 + k2) / MS, k2 / MS, b1 / MS, -(b1 + b2) / MS, b2 / MS],
        [0, k2 / MU, -(k2 + KT) / MU, 0, b2 / MU, -b2 / MU],
    ])
    b = np.array([[0], [0], [0], [0], [0], [KT / MU]])
    c = np.vstack([a[3], [1, -1, 0, 0, 0, 0], [0, 1, -1, 0, 0, 0], [0, 0, KT, 0, 0, 0]])
    d = np.array([[0], [0], [0], [-KT]])
    x0 = np.array([XR[0]] * 3 + [(XR[1] - XR[0]) / DT] * 3)  # start on the road, moving with it
    _, y, _ = signal.lsim((a, b, c, d), XR, TT, X0=x0)
    COUNT["sims"] += 1
    return y[LEAD_N:]


def wrms(x):
    """ISO 2631-1 weighted r.m.s. seat acceleration (m/s^2) over 0..4 s."""
    y = simulate(x)
    acc = np.concatenate([np.zeros(LEAD_N), y[:, 0]])
    aw = signal.lfilter(BZ, AZ, acc)[LEAD_N:]
    return np.sqrt(np.mean(aw ** 2))


def peaks(x):
    """Peak seat deflection (m), suspension deflection (m), tyre load ratio (-)."""
    y = simulate(x)
    return np.array([np.abs(y[:, 1]).max(), np.abs(y[:, 2]).max(),
                     np.abs(y[:, 3]).max() / ((MP + MS + MU) * G)])


def main() -> None:
    t0 = time.perf_counter()
    limits = peaks(NOMINAL)
    f0 = wrms(NOMINAL)
    cons = [{"type": "ineq", "fun": lambda s, i=i: 1 - peaks(s * NOMINAL)[i] / limits[i]} for i in range(3)]
    res = optimize.minimize(lambda s: wrms(s * NOMINAL) / f0, np.ones(4), method="SLSQP",
                            bounds=[(0.5, 2.0)] * 4, constraints=cons,
                            options={"maxiter": 200, "ftol": 1e-9})
    wall = time.perf_counter() - t0
    x = res.x * NOMINAL
    from qcar.optimizer.problem import resolve
    from qcar.optimizer.spec import ProblemSpec

    prob = resolve(ProblemSpec())
    check = prob.evaluate(dict(zip(("b1", "b2", "k1", "k2"), x.tolist())))
    print(json.dumps({"wall_s": wall, "iterations": int(res.nit), "simulations": COUNT["sims"],
                      "success": bool(res.success), "message": str(res.message),
                      "design": dict(zip(("b1", "b2", "k1", "k2"), x.tolist())),
                      "wrms_own": float(res.fun * f0), "nominal_own": float(f0),
                      "qcar_wrms": float(check["wrms"]),
                      "qcar_limits_ok": bool(all(check[c] <= lim * 1.01 for c, lim in prob.limits.items()))}))


if __name__ == "__main__":
    main()
