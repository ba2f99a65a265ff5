"""Validity checks of a run: where the linear model or the sampling stops being right.

A linear quarter car is valid only while the tyre stays on the road and the
suspension and seat stay inside their travel; a sampled run is valid only
while the road's band and the Wk band lie below the Nyquist frequency. Every
command reports the same plain records (:class:`Finding`): one stderr line
each (:func:`lines`) and a ``warnings`` list in its JSON files
(:func:`records`), or a column in ``cases.csv`` (:func:`column`).

Tyre lift-off is one-sided. The dynamic tyre force ``f = kt (x3 - xr) + bt
(x3' - xr')`` acts -f on the wheel, so the road pushes with ``W - f`` and the
tyre leaves the road when ``f`` reaches +W (the unloading side); a force of -W
only doubles the load. The measure is the unloading ratio ``max f / W``
(``tire_lift_off_ratio``), not the road-holding ``max |f| / W``. Lift-off is
also a hard limit of the optimizer: a design whose unloading ratio reaches
:data:`LIFT_OFF` is never ``optimal``.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

from . import weighting
from .road import BumpRoad, ISO8608Road, ProfileRoad, SineRoad
from .scenario import Scenario

#: Peak unloading dynamic tyre force (max f, one-sided) over the static wheel load at which
#: the tyre leaves the road (-).
LIFT_OFF = 1.0

#: Optional travel limits, given like vehicle parameters (``--set``, ``[parameters]``), in m:
#: the peak |x2 - x3| and |x1 - x2| a run may reach.
RATTLE_PARAMETERS: dict[str, str] = {
    "rattle_space": "suspension_defl_max",
    "seat_rattle_space": "seat_suspension_defl_max",
}

#: Fewest samples across a bump for its shape to be resolved.
BUMP_SAMPLES = 20


class ValidityWarning(UserWarning):
    """The Python category of a :class:`Finding` (``qcar.ValidityWarning``): the API
    raises each finding as a :func:`warnings.warn` of this category."""


@dataclass(frozen=True)
class Finding:
    """One validity warning.

    Attributes
    ----------
    code : str
        ``tyre_lift_off``, ``rattle_space``, ``seat_rattle_space``,
        ``road_aliasing``, ``bump_unresolved``, ``weighting_aliasing`` or
        ``weighting_start_up`` (:func:`qcar.models.comfort.start_up`).
    message : str
        One sentence for a human.
    value, limit : float or None
        The offending value and its threshold (SI, or the ratio).
    """

    code: str
    message: str
    value: float | None = None
    limit: float | None = None


def split_rattle(params: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, float]]:
    """Separate the travel limits from the vehicle parameters.

    Returns ``(vehicle parameters, {rattle name: limit in m})``. Raises
    ``ValueError`` for a limit that is not a positive finite number.
    """
    vehicle, rattle = {}, {}
    for k, v in params.items():
        if k in RATTLE_PARAMETERS:
            val = float(v)
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"parameter {k} must be a travel > 0 m, got {v!r}")
            rattle[k] = val
        else:
            vehicle[k] = v
    return vehicle, rattle


def physical(flat: Mapping[str, Any], rattle: Mapping[str, float] | None = None,
             who: str = "") -> list[Finding]:
    """Tyre lift-off and rattle-space findings of one design's flat metrics.

    Parameters
    ----------
    flat : mapping
        ``tire_lift_off_ratio`` (-, the one-sided unloading ratio) and, for rattle checks,
        ``suspension_defl_max`` / ``seat_suspension_defl_max`` (m). With ``tire_lift_offs``
        (a car whose tyre may leave the road, ``tire_lift_off = 1``) lift-off is no finding:
        the model holds there, and the counts say how often and how long.
    rattle : mapping, optional
        :data:`RATTLE_PARAMETERS` limits (m).
    who : str
        Prefix naming the design (``"optimal design: "``).
    """
    out = []
    ratio = flat.get("tire_lift_off_ratio")
    modelled = flat.get("tire_lift_offs") is not None  # tire_lift_off = 1: leaving the road is the model's
    if not modelled and ratio is not None and math.isfinite(float(ratio)) and float(ratio) >= LIFT_OFF:
        out.append(Finding(
            "tyre_lift_off",
            f"{who}peak unloading dynamic tyre force is {float(ratio):.3g} x the static wheel load: "
            "the tyre lifts off the road, where the linear model (a tyre that pulls on the road) "
            "is not valid", float(ratio), LIFT_OFF))
    for name, key in RATTLE_PARAMETERS.items():
        lim = (rattle or {}).get(name)
        val = flat.get(key)
        if lim is not None and val is not None and float(val) > lim:
            what = "suspension" if name == "rattle_space" else "seat"
            out.append(Finding(
                name, f"{who}peak {what} deflection {1e3 * float(val):.4g} mm exceeds the "
                      f"{name} of {1e3 * lim:.4g} mm: the {what} would hit its bump stops",
                float(val), lim))
    return out


#: The optimizer's measure names (``optimum.json`` ``measures``) as flat metric keys.
MEASURE_KEYS = {"lift_off": "tire_lift_off_ratio", "susp_defl": "suspension_defl_max",
                "seat_defl": "seat_suspension_defl_max"}


def from_measures(measures: Mapping[str, Any], rattle: Mapping[str, float] | None = None,
                  who: str = "") -> list[Finding]:
    """:func:`physical` on the optimizer's measures (``lift_off``, ``susp_defl``, ``seat_defl``)."""
    return physical({MEASURE_KEYS[k]: v for k, v in measures.items() if k in MEASURE_KEYS}, rattle, who)


def road_band_hz(scenario: Scenario) -> float | None:
    """Highest temporal frequency (Hz) the road puts in at the scenario's speed, if bounded."""
    road = scenario.make_road()
    v = scenario.speed
    if isinstance(road, ISO8608Road):
        return road.nmax * v
    if isinstance(road, SineRoad):
        return v / road.wl
    if isinstance(road, ProfileRoad):
        import numpy as np

        dx = float(np.min(np.diff(road.x)))
        return v / (2.0 * dx)
    return None


def sampling(scenario: Scenario) -> list[Finding]:
    """Aliasing findings: the road band or the Wk band above the Nyquist frequency."""
    out = []
    nyq = 0.5 / scenario.dt
    top = road_band_hz(scenario)
    if top is not None and top > nyq:
        out.append(Finding(
            "road_aliasing",
            f"the road's band reaches {top:.4g} Hz at {scenario.speed_kmh:g} km/h, above the Nyquist "
            f"frequency {nyq:.4g} Hz of dt = {scenario.dt:g} s: the road is aliased; use a smaller --dt",
            top, nyq))
    road = scenario.make_road()
    if isinstance(road, BumpRoad):
        samples = road.l / (scenario.speed * scenario.dt)
        if samples < BUMP_SAMPLES:
            out.append(Finding(
                "bump_unresolved",
                f"the {road.l:g} m bump lasts {samples:.3g} samples at {scenario.speed_kmh:g} km/h and "
                f"dt = {scenario.dt:g} s (fewer than {BUMP_SAMPLES}): its shape is not resolved",
                samples, float(BUMP_SAMPLES)))
    return out + weighting_band(scenario.dt)


def weighting_band(dt: float) -> list[Finding]:
    """``weighting_aliasing`` when sampling at ``dt`` (s) cannot resolve the 80 Hz band
    (``value`` the sample rate, ``limit`` the rate needed, Hz); used by every command."""
    note = weighting.nyquist_note(dt)
    return [Finding("weighting_aliasing", note, 1.0 / dt, 2 * weighting.BAND_TOP_HZ)] if note else []


def records(findings: Iterable[Finding]) -> list[dict[str, Any]]:
    """The ``warnings`` list of a JSON file."""
    return [asdict(f) for f in findings]


def lines(findings: Iterable[Finding]) -> list[str]:
    """One ``warning: ...`` line per finding, for stderr."""
    return [f"warning: {f.message}" for f in findings]


def column(findings: Iterable[Finding]) -> str:
    """The ``warnings`` cell of a CSV row: the codes joined by ``;`` (empty when valid)."""
    return ";".join(dict.fromkeys(f.code for f in findings))
