"""The content of the report figures: roads against distance, limit and lift-off lines,
transmissibilities and PSDs, on the infrastructure of :mod:`optimizer.outputs.plots`.

Every axis names its quantity and unit; every limit that exists is drawn; the
legend of each design carries its a_w.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from . import plots

#: Limit line style (dashed) and the lift-off line style (dash-dot, red).
LIMIT_STYLE = {"color": "0.35", "ls": "--", "lw": 0.9}
LIFT_STYLE = {"color": "tab:red", "ls": "-.", "lw": 1.0}


def aw_label(name: str, sim) -> str:
    """``name (a_w 0.316 m/s², this record)`` from the simulation's seat Wk signal: the r.m.s.
    over the record, and the legend says so (a stationary report's values are not the record's)."""
    from qcar.models import comfort

    aw = float(comfort.rms(sim.signals["seat_wacc"][0], sim.scenario.dt))
    return f"{name} (a_w {aw:.3f} m/s², this record)"


def seat_word(model) -> str:
    """``seat`` for models with a seat, ``body`` for those without (qc2: the occupant rides on the body)."""
    return "seat" if "seat" in model.bodies else "body"


def road_profile(path: Path, scenario) -> None:
    """Road height (mm) against distance (m).

    A random or measured road is drawn over the drive; a bump, step or sine
    from 1 m before its start to a few lengths after, so its shape is visible
    (it is flat before x = 0 and, for the bump and step, after).
    """
    from qcar.models.road import BumpRoad, SineRoad, StepRoad

    road = scenario.make_road()
    length = scenario.speed * scenario.duration_s
    if isinstance(road, BumpRoad):
        x = np.linspace(-1.0, max(3.0 * road.l, 2.0), 4001)
    elif isinstance(road, StepRoad):
        x = np.linspace(-1.0, 2.0, 4001)
    elif isinstance(road, SineRoad):
        x = np.linspace(-1.0, min(length, 4 * road.wl), 4001)
    else:
        x = None
    if x is not None:
        z = road.height(x)
    else:  # the drive's own grid: the simulator's samples (chirp z-transform, 3 ms, not the
        # direct harmonic sum's 0.6 s; equal to ~1e-14 m)
        x = scenario.speed * (scenario.grid()[scenario.lead_steps:])
        z = scenario.road_samples(road)[scenario.lead_steps:]
    fig, ax = plots.subplots(figsize=(7, 3.2))
    plots.line(ax, x, z * 1e3, lw=0.9)
    ax.set_xlabel("distance x (m)")
    ax.set_ylabel("road height z (mm)")
    ax.set_title(f"Road profile: {scenario.road}")
    ax.grid(True, alpha=0.3)
    plots.fixed_margins(fig)
    plots.save(fig, path)


def with_limits(path: Path, t: np.ndarray, series: Sequence[tuple[str, np.ndarray]], ylabel: str,
                title: str, limit: float | None = None, limit_label: str = "limit",
                lift_off: float | None = None,
                lift_label: str = "lift-off (dynamic force = +static load)") -> None:
    """Time series with the ±limit lines and, for the tyre, the lift-off line at ``lift_off``.

    The lift-off line is on the unloading side: the dynamic tyre force acts -f on
    the wheel, so the tyre leaves the road at f = +W (a tyre deflection of +W/kt).
    """
    fig, ax = plots.subplots(figsize=(7, 3.4))
    for label, y in series:
        plots.line(ax, t, y, label=label, lw=0.9)
    if limit is not None and math.isfinite(limit):
        ax.axhline(limit, label=f"±{limit_label}", **LIMIT_STYLE)
        ax.axhline(-limit, **LIMIT_STYLE)
    if lift_off is not None:
        ax.axhline(lift_off, label=lift_label, **LIFT_STYLE)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    plots.fixed_margins(fig)
    plots.save(fig, path)


def force_velocity(path: Path, rel_vel: np.ndarray, force: np.ndarray, title: str,
                   limit: float | None = None, limit_label: str = "limit") -> None:
    """An actuator's force against the suspension's relative velocity ``v = x2' - x3'``, one
    point a sample, with the ±limit lines; the shares of the four quadrants in the legend (a
    passive or semi-active damper stays in I and III, where ``P = -d v <= 0``)."""
    fig, ax = plots.subplots(figsize=(5.6, 4.2))
    diss = float(np.mean(force * rel_vel >= 0))
    ax.plot(rel_vel, force, ".", ms=1.5, alpha=0.5,
            label=f"samples: {100 * diss:.0f}% dissipative (I, III), {100 * (1 - diss):.0f}% active (II, IV)")
    if limit is not None and math.isfinite(limit):
        ax.axhline(limit, label=f"±{limit_label}", **LIMIT_STYLE)
        ax.axhline(-limit, **LIMIT_STYLE)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.axvline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("relative velocity v = x2' - x3' (m/s)")
    ax.set_ylabel("actuator force d (N)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    plots.save(fig, path)


def frequency_response(model, params: Mapping[str, float], output: str, f: np.ndarray) -> np.ndarray:
    """Complex ``output / road height`` at ``f`` (Hz), road velocity included when bt > 0."""
    ss = model.matrices(params, (output,))
    a, b0, b1 = ss.A[0], ss.B0[0], ss.B1[0]
    c, d0, d1 = ss.C[0, 0], ss.D0[0, 0], ss.D1[0, 0]
    eye = np.eye(a.shape[0])
    out = np.empty(f.size, dtype=complex)
    for k, fk in enumerate(f):
        s = 2j * math.pi * fk
        out[k] = c @ np.linalg.solve(s * eye - a, b0 + s * b1) + d0 + s * d1
    return out


def transmissibility(path: Path, model, designs: Sequence[tuple[str, Mapping[str, float]]]) -> None:
    """|seat (body) acceleration / road height| (1/s²), unweighted and Wk-weighted, per design."""
    from qcar.models import weighting

    f = np.logspace(-1, 2, 400)
    word = seat_word(model)
    fig, ax = plots.subplots(figsize=(7, 3.8))
    for label, p in designs:
        h = np.abs(frequency_response(model, p, "seat_acc", f))
        (ln,) = ax.loglog(f, h, lw=0.9, label=f"{label}: |a_{word} / z_road|")
        ax.loglog(f, h * weighting.magnitude(f), lw=0.9, ls="--", color=ln.get_color(),
                  label=f"{label}: Wk-weighted")
    _finish_spectrum(fig, ax, path, "frequency f (Hz)", f"|{word} acceleration / road height| (1/s²)",
                     f"{word.capitalize()} acceleration transmissibility")


def _finish_spectrum(fig, ax, path: Path, xlabel: str, ylabel: str, title: str) -> None:
    """Labels, log grid and legend of a spectrum plot, then save it."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    plots.fixed_margins(fig)
    plots.save(fig, path)


def _psd(y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (Hann, 50% overlap, about 8 segments), as scipy.signal.welch."""
    from qcar.models.spectral import welch

    n = max(16, min(y.size, int(2 ** np.floor(np.log2(max(y.size / 4, 16))))))
    return welch(y, 1.0 / dt, n)


def road_psd(path: Path, scenario, road_samples: np.ndarray) -> None:
    """The driven road's spatial PSD Gd(n) (m³) against its ISO 8608 class and the class band."""
    from qcar.models.road import ISO8608_GD0, N0, ISO8608Road

    road = scenario.make_road()
    f, p = _psd(road_samples, scenario.dt)
    n, gd = f / scenario.speed, p * scenario.speed  # temporal to spatial: n = f/v, Gd = v G(f)
    keep = n > 0
    fig, ax = plots.subplots(figsize=(7, 3.8))
    ax.loglog(n[keep], gd[keep], lw=0.9, label="driven road (Welch)")
    if isinstance(road, ISO8608Road):
        nn = np.logspace(np.log10(road.nmin), np.log10(road.nmax), 50)
        g0 = ISO8608_GD0[road.road_class]
        ax.loglog(nn, g0 * (nn / N0) ** -2, color="k", lw=1.0,
                  label=f"class {road.road_class}, Gd(n0) {g0:.3g} m³")
        ax.fill_between(nn, g0 / 2 * (nn / N0) ** -2, g0 * 2 * (nn / N0) ** -2, color="0.85",
                        label=f"class {road.road_class} band (Gd(n0)/2 .. 2 Gd(n0))")
        ax.set_xlim(road.nmin, road.nmax)
        # the band's own range: the Welch estimate beyond nmax (no road content) would squash it
        ax.set_ylim(g0 / 20 * (road.nmax / N0) ** -2, g0 * 20 * (road.nmin / N0) ** -2)
    _finish_spectrum(fig, ax, path, "spatial frequency n (cycles/m)", "displacement PSD Gd(n) (m³)",
                     f"Road PSD against ISO 8608: {scenario.road}")


def acceleration_psd(path: Path, model, sims: Sequence[tuple[str, object]]) -> None:
    """PSD of the seat (body) acceleration (m²/s³ = (m/s²)²/Hz) of each design, unweighted."""
    word = seat_word(model)
    fig, ax = plots.subplots(figsize=(7, 3.8))
    for label, sim in sims:
        f, p = _psd(sim.signals["seat_acc"][0], sim.scenario.dt)
        keep = (f > 0) & (f <= 100)
        ax.loglog(f[keep], p[keep], lw=0.9, label=aw_label(label, sim))
    _finish_spectrum(fig, ax, path, "frequency f (Hz)", f"{word} acceleration PSD ((m/s²)²/Hz)",
                     f"{word.capitalize()} acceleration PSD")


def control_force(path: Path, sim, index: int = 0) -> None:
    """The control force over time with its limit (``force_max`` of an active law; a semi-active
    damper's reach ``c_min v`` .. ``c_max v`` as a band), and against the relative velocity
    ``v = v2 - v3`` (a semi-active damper stays in quadrants I and III), in one figure."""
    from qcar.models.metrics import actuator_metrics

    control = sim.control
    t = sim.t
    v = sim.signals["body_vel"][index] - sim.signals["wheel_vel"][index]
    active = control.active
    force = sim.signals["actuator_force" if active else "damper_force"][index]
    name = "actuator force d" if active else "controlled damper force c(t) v"
    fig, (ax, bx) = plots.subplots(1, 2, figsize=(11, 3.8))
    if not active:
        lo, hi = control.get("c_min") * v, control.get("c_max") * v
        ax.fill_between(t, np.minimum(lo, hi), np.maximum(lo, hi), color="0.85", lw=0,
                        label="reach: c_min v .. c_max v")
    plots.line(ax, t, force, label=name, lw=0.9)
    fmax = control.get("force_max") if active else None
    if fmax is not None:
        ax.axhline(fmax, label=f"±force_max = {fmax:g} N", **LIMIT_STYLE)
        ax.axhline(-fmax, **LIMIT_STYLE)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(f"{name} (N)")
    figs = actuator_metrics(force, v, sim.scenario.dt)  # the numbers of metrics.json's control section
    ax.set_title(f"{control.law}: force over time (r.m.s. {figs['force_rms']:.4g} N, "
                 f"peak {figs['force_peak']:.4g} N)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    bx.plot(v, force, ".", ms=1.5, alpha=0.5, label=name)
    if not active:
        vv = np.array([v.min(), v.max()])
        for c, style in (("c_min", ":"), ("c_max", "--")):
            bx.plot(vv, control.get(c) * vv, style, color="k", lw=0.9, label=f"{c} v")
    if fmax is not None:
        bx.axhline(fmax, label=f"±force_max = {fmax:g} N", **LIMIT_STYLE)
        bx.axhline(-fmax, **LIMIT_STYLE)
    bx.axhline(0.0, color="0.5", lw=0.6)
    bx.axvline(0.0, color="0.5", lw=0.6)
    bx.set_xlabel("relative velocity v = v2 - v3 (m/s), extension positive")
    bx.set_ylabel(f"{name} (N)")
    bx.set_title(f"force against relative velocity (P = -F v: mean {figs['power_mean']:.4g} W)")
    bx.grid(True, alpha=0.3)
    bx.legend(loc="best", fontsize=8)
    plots.save(fig, path)


def damper_law(params: Mapping, velocity: np.ndarray) -> np.ndarray:
    """The main damper's force (N, ``f_susp``'s sign) at relative velocities ``velocity``
    (m/s, rebound > 0) for one design's parameters, from the model's own force law
    (:func:`models.vehicle.element_forces` with the indicators of its switches)."""
    from qcar.models.vehicle import element_forces, element_switches

    v = np.asarray(velocity, float)
    zero = 0.0 * v
    sw = element_switches(params, None, zero, v, zero, zero, 0.0)
    on = {k: (np.asarray(s) > 0).astype(float) for k, s in sw.items()}
    p = {**params, "tire_lift_off": 0.0}  # the damper alone: no tyre switch
    return np.asarray(element_forces(p, zero, v, zero, zero, 0.0, on)["damper"], float) + zero


def damper_curve(path: Path, params: Mapping, rate: np.ndarray, force: np.ndarray) -> None:
    """Damper force (N) against relative velocity x2' - x3' (m/s, rebound > 0): the law used
    (the measured table minus its gas offset, scaled, or the dual rates), the measured points,
    and the run's operating range (``rate``, ``force``: its samples) marked."""
    table = params.get("damper_curve")
    lo, hi = float(np.min(rate)), float(np.max(rate))
    span = max(hi - lo, 1e-6)
    a, b = lo - 0.25 * span, hi + 0.25 * span
    if table is not None:
        vs = np.asarray(table[0], float)
        a, b = min(a, float(vs[0])), max(b, float(vs[-1]))
    v = np.linspace(a, b, 801)
    if table is not None:  # the breakpoints exactly, so the drawn law has its corners
        v = np.union1d(v, np.asarray(table[0], float)[(table[0] >= a) & (table[0] <= b)])
    fig, ax = plots.subplots(figsize=(7, 3.8))
    ax.axvspan(lo, hi, color="tab:green", alpha=0.12,
               label=f"range in this run: {lo:.3g} to {hi:.3g} m/s")
    ax.plot(rate, force, ".", ms=1.5, color="tab:green", alpha=0.5, label="this run's samples")
    if table is None:
        law = (f"law used: b2 {float(params['b2']):g} N s/m (compression), "
               f"b2_rebound {float(params.get('b2_rebound', params['b2'])):g} N s/m")
    else:
        law = (f"law used: table x {float(params.get('curve_compression_scale', 1.0)):g} (compression), "
               f"x {float(params.get('curve_rebound_scale', 1.0)):g} (rebound)")
    ax.plot(v, damper_law(params, v), lw=1.2, color="tab:blue", label=law)
    if table is not None:
        offset = float(params.get("curve_offset", 0.0))
        ax.plot(table[0], np.asarray(table[1], float) - offset, "o", ms=4, mfc="none", color="k",
                label="measured points" + (f" minus curve_offset {offset:g} N" if offset else ""))
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(0.0, color="0.6", lw=0.6)
    peak = float(np.max(np.abs(force)))
    ax.set_xlabel("relative velocity x2' - x3' (m/s; rebound > 0, compression < 0)")
    ax.set_ylabel("damper force (N)")
    ax.set_title(f"Damper force against velocity (peak |force| in this run {peak:.4g} N)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    plots.save(fig, path)
