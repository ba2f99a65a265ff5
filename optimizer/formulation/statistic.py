"""The stationary statistic: long-run r.m.s. values on an ISO 8608 road.

With ``statistic = "stationary"`` the objective and constraint names of
:mod:`optimizer.formulation.objectives` keep their meaning but are evaluated on the
stationary response instead of one finite record:

* objectives ``wrms``, ``rms`` and ``tire-load`` are the stationary r.m.s.
  values sigma of the Wk-weighted seat acceleration, the unweighted seat
  acceleration and the dynamic tyre force (``vdv`` has no stationary value:
  it grows with the exposure time);
* the peak constraint names ``susp_defl``, ``seat_defl`` and ``tire_load``
  mean ``K sigma <= limit``, K the ``sigma`` factor (default 3);
* the ``*_rms`` names mean ``sigma <= limit``.

For a Gaussian response, ``P(|y| > K sigma) = erfc(K / sqrt 2)``: 31.7 % for
K = 1, 4.55 % for K = 2, 0.27 % for K = 3 and 0.0063 % for K = 4.

The values come from the Lyapunov equation of the vehicle plus the Wk filter
(:func:`qcar.models.stationary.stationary_rms`); :func:`simulation_check`
confirms them by one exact simulation over a full period of the road's
harmonics.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from qcar.models.road import ISO8608Road
from qcar.models.scenario import Scenario
from qcar.models.vehicle import VehicleModel

from .errors import UsageError
from .objectives import CONSTRAINTS, OBJECTIVES, Measure

#: The statistics a problem can be posed in.
STATISTICS = ("record", "stationary")
#: Default K of ``K sigma <= limit`` for the peak names.
DEFAULT_SIGMA = 3.0
#: Relative agreement required between the long simulation and the Lyapunov r.m.s.
SIMULATION_TOLERANCE = 0.02
#: The check simulation is refused above this many samples (memory and time).
MAX_CHECK_SAMPLES = 4_000_000

#: The stationary value (key of ``stationary_rms``) of each signal a measure reduces.
STATIONARY_KEY = {"seat_wacc": "seat_wrms", "seat_acc": "seat_acc_rms", "seat_defl": "seat_defl_rms",
                  "susp_defl": "susp_defl_rms", "tire_force": "tire_load_rms"}


def exceedance_probability(sigma: float) -> float:
    """Two-sided Gaussian probability ``P(|y| > sigma * std)`` (-)."""
    return math.erfc(sigma / math.sqrt(2.0))


def check_sigma(value: Any) -> float:
    """``--sigma``: a finite number > 0, else a one-line :class:`UsageError`."""
    try:
        k = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"--sigma must be a number > 0, got '{value}'") from None
    if not (math.isfinite(k) and k > 0):
        raise UsageError(f"--sigma must be a finite number > 0, got '{value}'")
    return k


def check_statistic(value: Any) -> str:
    """``record`` or ``stationary``, else a one-line :class:`UsageError`."""
    if value not in STATISTICS:
        raise UsageError(f"unknown statistic '{value}' (known: {', '.join(STATISTICS)})")
    return value


def stationary_road(scenario: Scenario) -> ISO8608Road:
    """The scenario's ISO 8608 road; any other road has no stationary statistic."""
    road = scenario.make_road()
    if not isinstance(road, ISO8608Road):
        raise UsageError(f"--statistic stationary needs an ISO 8608 road (iso8608:A..H), "
                         f"not '{scenario.road}'")
    return road


def check_measures(names, model: VehicleModel, params: Mapping[str, Any]) -> None:
    """Refuse measures without a finite stationary value (one line each).

    ``vdv`` grows with the exposure time; a tyre damper ``bt > 0`` feeds white
    road velocity straight into the tyre force, whose variance is then unbounded.
    """
    for name in names:
        m = _measure(name)
        if m.power == 4:
            raise UsageError(f"objective '{name}' has no stationary value (the VDV grows with the "
                             "exposure time); use wrms, rms or tire-load with --statistic stationary")
        if m.signal == "tire_force" and float(params.get("bt", 0.0)) > 0:
            raise UsageError(f"'{name}' is unbounded in the stationary statistic when bt > 0 (white "
                             "road velocity acts on the tyre damper); set bt = 0 or use --statistic record")


def _measure(name: str) -> Measure:
    return OBJECTIVES[name] if name in OBJECTIVES else CONSTRAINTS[name]


def factor(name: str, sigma: float) -> float:
    """Multiplier of the stationary sigma in measure ``name``: K for peaks, 1 for r.m.s."""
    return sigma if _measure(name).power == 0 else 1.0


def measures(model: VehicleModel, params: Mapping[str, Any], road_class: str, speed: float,
             sigma: float, names) -> dict[str, np.ndarray]:
    """Stationary values of the measures ``names`` for one or many designs.

    ``model``, ``params`` (arrays: one value per design), ``road_class`` and
    ``speed`` (m/s) are those of :func:`models.stationary.stationary_rms`.

    Parameters
    ----------
    sigma : float
        K of ``K sigma`` for the peak names.
    names : iterable of str
        Objective and constraint names; ``vdv`` is skipped.

    Returns
    -------
    dict of ndarray
        Value per name in the measure's unit (m/s^2, N, m or the tyre-load ratio).
    """
    from qcar.models.stationary import stationary_rms

    p = model.params(params)
    st = stationary_rms(model, p, road_class, speed)
    load = np.asarray(model.static_wheel_load(p), float)
    out = {}
    for name in names:
        m = _measure(name)
        if m.power == 4:
            continue
        val = st[STATIONARY_KEY[m.signal]] * factor(name, sigma)
        out[name] = val / load if m.per_static_load else val
    return out


def check_scenario(scenario: Scenario) -> Scenario:
    """The scenario of the check simulation: the same road and seed over at
    least one full period of its harmonics (``1/dn`` of distance)."""
    road = stationary_road(scenario)
    period = 1.0 / road.dn / scenario.speed
    steps = math.ceil(period / scenario.dt - 1e-9)
    if steps > MAX_CHECK_SAMPLES:
        raise UsageError(f"the stationary check simulation would need {steps} samples (one road "
                         f"period, {period:.0f} s at dt = {scenario.dt:g} s); use a larger dn in the "
                         "road spec or a larger --dt")
    return Scenario(road=scenario.road, speed_kmh=scenario.speed_kmh, duration_s=steps * scenario.dt,
                    seed=scenario.seed, dt=scenario.dt, lead_in_s=scenario.lead_in_s)


def row_ok(row: Mapping[str, Mapping[str, float]], tolerance: float = SIMULATION_TOLERANCE) -> bool:
    """Whether one design's long simulation agrees with its Lyapunov values within ``tolerance``
    (a row of :func:`simulation_check`; a value that is zero in both, such as a seat-less
    model's seat deflection, agrees)."""
    return all(v["rel_error"] <= tolerance for v in row.values() if v["lyapunov"] > 0 or v["simulated"] > 0)


def simulation_check(model: VehicleModel, designs: list[Mapping[str, float]], scenario: Scenario,
                     tolerance: float = SIMULATION_TOLERANCE) -> dict[str, Any]:
    """Lyapunov r.m.s. values against one long exact simulation of each design.

    Over exactly one period of the harmonic road the simulated mean square is
    the sum over harmonics, free of seed error; the Lyapunov value has no band
    limits. For the tyre force (``bt = 0``: ``kt`` times the tyre deflection,
    whose transfer from road velocity tends to ``-1/s``) the variance above
    the road's upper band limit ``w_max = 2 pi nmax V`` is
    ``q kt^2 / (pi w_max)`` (about 5 % of it at 40 km/h) and is removed
    before comparing.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    designs : list of mapping
        Full parameter sets, one per design (simulated in one batch).
    scenario : Scenario
        The problem's scenario (road, seed, speed, dt); see :func:`check_scenario`.
    tolerance : float
        Relative agreement required.

    Returns
    -------
    dict
        ``duration_s``, ``tolerance``, ``ok`` and per design the simulated and
        Lyapunov r.m.s. and their relative differences.
    """
    from qcar.models import comfort
    from qcar.models.linear import simulate
    from qcar.models.stationary import stationary_rms, velocity_intensity

    sc = check_scenario(scenario)
    road = stationary_road(sc)
    arrays = {k: np.array([float(d[k]) for d in designs]) for k in designs[0]}
    signals = ("seat_acc", "seat_defl", "susp_defl", "tire_force")
    sim = simulate(model, arrays, sc, outputs=signals)
    lyap = stationary_rms(model, arrays, road.road_class, sc.speed)
    q = velocity_intensity(road.road_class, sc.speed)
    w_max = 2.0 * math.pi * road.nmax * sc.speed
    rows, ok = [], True
    for i in range(len(designs)):
        row: dict[str, Any] = {}
        for sig, key in STATIONARY_KEY.items():
            got = float(comfort.rms(sim.signals[sig][i], sc.dt))
            ref = float(lyap[key][i])
            if sig == "tire_force":
                ref = math.sqrt(max(ref ** 2 - q * float(arrays["kt"][i]) ** 2 / (math.pi * w_max), 0.0))
            rel = abs(got / ref - 1.0) if ref > 0 else abs(got)
            row[key] = {"simulated": got, "lyapunov": ref, "rel_error": rel}
        ok = ok and row_ok(row, tolerance)
        rows.append(row)
    return {"duration_s": sc.duration_s, "dt": sc.dt, "seed": sc.seed, "tolerance": tolerance,
            "tyre_band_tail_removed": True, "ok": bool(ok), "designs": rows}
