"""``qcar simulate``: one design over one road."""
from __future__ import annotations

import argparse

from ..formulation.options import add_control, add_model, add_out, add_scenario, input_files
from ..outputs.writers import TIMESERIES_COLUMNS as COLUMNS
from ..outputs.writers import timeseries_columns

__all__ = ["COLUMNS", "DESCRIPTION", "add_arguments", "design_params", "document", "number", "require_finite",
           "run", "summary_table", "timeseries_columns", "write_files", "write_plots"]

DESCRIPTION = (
    "Simulate the quarter car over a road with the exact LTI time stepper (a car with nonlinear "
    "elements, --set b2_rebound=... or --damper-curve FILE: the event-located exact stepper). Writes "
    "DIR/timeseries.csv (SI columns: t s, road m, *_disp m, *_vel m/s, *_acc m/s^2, seat_wacc "
    "m/s^2 (ISO 2631-1 Wk), seat_defl = x1-x2 m, susp_defl = x2-x3 m, tire_defl = x3-xr m, "
    "tire_force N (dynamic); a nonlinear car adds damper_force, spring_force, stop_force N, "
    "tire_contact and with arm_length arm_angle rad, arm_rate rad/s, arm_acc rad/s^2), "
    "DIR/metrics.json and PNG plots (damper_curve.png for a damper curve or dual-rate damper)."
)

def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar simulate``."""
    add_scenario(p)
    add_model(p)
    add_control(p)
    p.add_argument("--design", metavar="FILE", default=None,
                   help="simulate the design in FILE (design.toml from qcar optimize: model and "
                        "[parameters], SI); --set overrides it")
    add_out(p)


def write_plots(out, sim, label_suffix: str = "", share: tuple[int, int] | None = None) -> None:
    """Road against distance, seat (body) displacement and acceleration, tyre deflection with the
    lift-off line, transmissibility, road PSD against its ISO 8608 class, acceleration PSD (and a
    controlled car's force); for a car with a damper curve or a dual-rate damper, the damper
    force against velocity.

    ``share = (k, n)`` draws figures ``k, k + n, ...`` only (a figure worker's share);
    None draws them all.
    """
    from qcar.models.nonlinear import compression_rates, is_nonlinear

    from ..outputs import figures, plots
    from ..outputs.figureworker import shared

    t, i = sim.t, 0
    word = figures.seat_word(sim.model)
    title = "Passenger seat" if word == "seat" else "Body (the occupant rides on it)"
    kt = float(_one(sim.params["kt"]))
    # the unloading side: kt (x3 - xr) = +W lifts the tyre off (the road pushes with W - f)
    lift = float(sim.static_load[i]) / kt * 1e3 if not _one(sim.params.get("bt", 0.0)) else None
    control = getattr(sim, "control", None)
    controlled = control is not None and not control.passive

    def response() -> None:
        weighted = figures.aw_label("Wk-weighted", sim)
        plots.stacked(out.path("seat_response.png"), t, [
            (f"{word} acceleration (m/s²)", [("unweighted", sim.signals["seat_acc"][i]),
                                             (weighted, sim.signals["seat_wacc"][i])]),
            (f"{word} displacement (mm)", [(word, sim.signals["seat_disp"][i] * 1e3)]),
        ], f"{title} response")

    def transmissibility() -> None:
        if is_nonlinear(sim.params) or controlled:  # the frequency response of the car linearised, named so
            lin = compression_rates(sim.model, {k: _one(v) for k, v in sim.params.items()})
            label = ("passive elements (the control law not included)" if controlled
                     else "linearised, compression rates")
            figures.transmissibility(out.path("transmissibility.png"), sim.model, [(label, lin)])
        else:
            figures.transmissibility(out.path("transmissibility.png"), sim.model,
                                     [("design", {k: float(v) for k, v in sim.params.items()})])

    drawings = [
        lambda: figures.road_profile(out.path("road_profile.png"), sim.scenario),
        lambda: plots.time_series(out.path("seat_displacement.png"), t,
                                  [(word, sim.signals["seat_disp"][i] * 1e3)],
                                  f"{word} displacement (mm)", f"{title} displacement"),
        response,
        lambda: figures.with_limits(out.path("tire_deflection.png"), t,
                                    [("tyre", sim.signals["tire_defl"][i] * 1e3)],
                                    "tyre deflection x3 - xr (mm)", "Tyre deflection", lift_off=lift,
                                    lift_label="lift-off (x3 - xr = +static load / kt)"),
        transmissibility,
        lambda: figures.road_psd(out.path("road_psd.png"), sim.scenario, sim.road),
        lambda: figures.acceleration_psd(out.path("seat_acceleration_psd.png"), sim.model,
                                         [("design", sim)]),
    ]
    if controlled:
        drawings.append(lambda: figures.control_force(out.path("control_force.png"), sim))
    one = {k: _one(v) for k, v in sim.params.items()}
    if "damper_curve" in one or "b2_rebound" in one:  # the damper law and where the run used it
        drawings.append(lambda: figures.damper_curve(out.path("damper_curve.png"), one,
                                                     sim.signals["body_vel"][i] - sim.signals["wheel_vel"][i],
                                                     sim.signals["damper_force"][i]))
    for draw in shared(drawings, share):
        draw()


def _one(v):
    """Design 0's value of a simulation's parameter (the damper table and scalars as they are)."""
    return v[0] if getattr(v, "ndim", 0) == 1 else v


def number(v, fmt: str = ".5g") -> str:
    """``v`` formatted, or ``n/a`` for an undefined (None or NaN) value."""
    if v is None or v != v:
        return "n/a"
    return format(v, fmt)


def require_finite(doc: dict, what: str = "") -> None:
    """:class:`NonFiniteResult` (exit 1, nothing written) naming the first metric
    of ``doc`` that must be finite and is not."""
    from qcar.models.metrics import non_finite

    from ..formulation.errors import NonFiniteResult

    bad = non_finite(doc)
    if bad:
        raise NonFiniteResult(f"{what + ': ' if what else ''}metric {bad[0]} is not finite"
                              + (f" (nor {len(bad) - 1} more)" if len(bad) > 1 else "")
                              + "; the response overflowed or is undefined for these inputs; nothing written")


def summary_table(doc: dict) -> str:
    """A short human-readable table of the main metrics."""
    rows = [
        ("seat weighted rms a_w", doc["seat"]["wrms"], "m/s^2"),
        ("seat VDV", doc["seat"]["vdv"], "m/s^1.75"),
        ("seat acceleration max", doc["seat"]["acc_max"], "m/s^2"),
        ("seat acceleration rms", doc["seat"]["acc_rms"], "m/s^2"),
        ("seat displacement max", doc["seat"]["disp_max"], "m"),
        ("suspension deflection max", doc["suspension"]["defl_max"], "m"),
        ("seat deflection max", doc["seat_suspension"]["defl_max"], "m"),
        ("tyre load ratio max", doc["tire"]["load_ratio_max"], "-"),
        ("tyre lift-off ratio", doc["tire"]["lift_off_ratio"], "-"),  # max f / W, 1 = lift-off
    ]
    if "stationary" in doc:
        rows.append(("stationary seat a_w", doc["stationary"]["seat_wrms"], "m/s^2"))
    if "stops" in doc:
        rows += [("bump-stop hits", doc["stops"]["hits"], "-"),
                 ("time on the stops", doc["stops"]["time_s"], "s")]
    if "lift_offs" in doc["tire"]:
        rows += [("tyre lift-offs", doc["tire"]["lift_offs"], "-"),
                 ("time airborne", doc["tire"]["airborne_s"], "s")]
    if "arm" in doc:
        rows += [("arm angle max", doc["arm"]["angle_max"], "rad"),
                 ("arm rate max", doc["arm"]["rate_max"], "rad/s"),
                 ("arm acceleration max", doc["arm"]["acc_max"], "rad/s^2")]
    lines = [f"  {name:<28s} {number(val):>12s} {unit}" for name, val, unit in rows]
    lines.append(f"  {'ISO 2631-1 comfort':<28s} {doc['seat']['comfort'] or 'n/a'}")
    if "note" in doc["seat"]:
        lines.append(f"  note: {doc['seat']['note']}")
    return "\n".join(lines)


def control_table(c: dict) -> str:
    """The control law's lines of the summary: its spec, force, power and energy."""
    rows = [("control", c["spec"], ""), ("force rms", number(c["force_rms"]), "N"),
            ("force peak", number(c["force_peak"]), "N"),
            ("mean power delivered", number(c["power_mean"]), "W"),
            ("energy supplied", number(c["energy_supplied_J"]), "J"),
            ("net energy delivered", number(c["energy_net_J"]), "J"),
            ("saturation fraction", number(c["saturation_fraction"]), "-")]
    lines = [f"  {name:<28s} {val:>12s} {unit}" for name, val, unit in rows]
    if "stationary" in c:
        label = "unsaturated " if c["stationary"]["unsaturated"] else ""
        lines.append(f"  {'stationary seat a_w':<28s} {number(c['stationary']['seat_wrms']):>12s} m/s^2 "
                     f"({label}LQR, Lyapunov)")
    return "\n".join(lines)


def design_params(args: argparse.Namespace) -> tuple[dict[str, float], str | None]:
    """The parameters and model of ``--design FILE`` (``({}, None)`` without one).

    Without ``--model`` the file's model is used; with it, they must agree.
    """
    return design_file(args)[:2]


def design_file(args: argparse.Namespace):
    """``(parameters, model, control)`` of ``--design FILE`` (``({}, None, None)`` without one)."""
    if not getattr(args, "design", None):
        return {}, None, None
    from ..formulation.designfile import load

    name, params, control = load(args.design, args.model)
    return params, name, control


def document(sim, params, rattle=None, index: int = 0) -> tuple[dict, list]:
    """``metrics.json`` of a one-design simulation and its validity findings.

    Parameters
    ----------
    sim : models.linear.Simulation
        The simulation.
    params : mapping
        Its vehicle parameters (SI), as recorded.
    rattle : mapping, optional
        Travel limits ``rattle_space`` / ``seat_rattle_space`` (m) to check.
    index : int
        The design of ``sim`` (0 for a one-design simulation).

    Returns
    -------
    (dict, list of models.validity.Finding)
        The document (its ``warnings`` the findings' records) and the findings.

    Raises
    ------
    NonFiniteResult
        A metric that must be finite is not, or the suspension travel passed the lower
        control arm's reach (``arm_angle`` undefined).
    """
    from qcar.models import validity
    from qcar.models.metrics import flatten, metrics_document
    from qcar.models.nonlinear import arm_reach

    from ..outputs.writers import record

    reach = arm_reach(sim, index)
    if reach is not None:
        from ..formulation.errors import NonFiniteResult

        raise NonFiniteResult(f"arm_angle is undefined: the suspension deflection reached {reach[0]:.4g} m, "
                              f"beyond the lower control arm's reach (arm_length {reach[1]:g} m); "
                              "nothing written")
    doc = metrics_document(sim, index)
    require_finite(doc)
    findings = validity.sampling(sim.scenario) + validity.physical(flatten(doc), rattle)
    doc.update(record(sim.model, params, sim.scenario))
    if rattle:
        doc["rattle_space"] = dict(rattle)
    doc["warnings"] = validity.records(findings)
    return doc, findings


def write_files(out, sim, doc: dict, figures=None) -> None:
    """``timeseries.csv``, ``metrics.json`` (``doc``) and the plots of a simulation into
    ``out``, an open :class:`optimizer.outputs.output.OutputDir` (the caller commits it).

    ``figures`` (:mod:`optimizer.outputs.figureworker`: a worker, or None to draw here)
    draws the plots while the files are written; they are all in place on return.
    """
    from ..outputs.figureworker import Folder, Inline
    from ..outputs.output import write_json
    from ..outputs.writers import timeseries_columns, write_csv

    figures = figures or Inline()
    if isinstance(figures, Inline):
        figures.share(write_plots, out, sim)
    else:  # the workers get the staging folder's path and the simulation's plain values
        figures.share(write_plots, Folder(out.path("")), sim)
    write_csv(timeseries_columns(sim), out.path("timeseries.csv"))
    write_json(out.path("metrics.json"), doc)
    figures.wait()


def run(args: argparse.Namespace) -> int:
    """Run ``qcar simulate``."""
    import sys

    from qcar.models import validity
    from qcar.models.control import check_simulable, parse
    from qcar.models.nonlinear import simulate

    from ..formulation.dampercurve import source
    from ..formulation.errors import UsageError
    from ..formulation.options import model_and_params, rattle_from, scenario_from
    from ..outputs import figureworker
    from ..outputs.output import OutputDir, default_out

    scenario = scenario_from(args)
    control = check_simulable(parse(args.control or "passive"))
    base, base_model, file_control = design_file(args)
    if file_control is not None and not file_control.passive:
        if args.control is not None and control != file_control:
            raise UsageError(f"--control {control} differs from the design file's control "
                             f"{file_control}; leave --control out to replay the design")
        control = file_control
    model, params = model_and_params(args, base, base_model)
    rattle = rattle_from(args)
    out_dir = args.out if args.out is not None else default_out("simulate")
    inputs = input_files(args, args.design, source(base))
    with OutputDir(out_dir, args.overwrite, inputs=inputs) as out:
        drawer = figureworker.renderer()
        try:  # the workers end before the folder is discarded (an interrupt, an error)
            sim = simulate(model, params, scenario, control=control)
            doc, findings = document(sim, params, rattle)
            write_files(out, sim, doc, drawer)
        finally:
            drawer.close()
        target = out.commit()
    print(f"{model.title}, {scenario.road} at {scenario.speed_kmh:g} km/h for {scenario.duration_s:g} s")
    print(summary_table(doc))
    if "control" in doc:
        print(control_table(doc["control"]))
    print(f"wrote {target}/timeseries.csv, metrics.json and plots")
    for line in validity.lines(findings):
        print(f"qcar simulate: {line}", file=sys.stderr)
    return 0
