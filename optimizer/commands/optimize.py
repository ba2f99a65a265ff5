"""``qcar optimize``: tune the suspension for ride comfort under limits."""
from __future__ import annotations

import argparse

from ..formulation.options import add_control, add_model, add_out, add_scenario, input_files
from ..formulation.spec import RECORD_METHODS

DESCRIPTION = (
    "Minimise an ISO 2631-1 ride-comfort objective over b1, b2 (N s/m) and k1, k2 (N/m) by direct "
    "collocation (CasADi + IPOPT), under path constraints on peak suspension deflection (m), seat "
    "deflection (m) and tyre load ratio (-). By default each limit is the nominal design's own value "
    "on the same scenario. The optimum is re-simulated with the exact time stepper. Writes "
    "DIR/optimum.json, DIR/design.toml (the optimum, for --design / --start), DIR/nominal.csv, "
    "DIR/optimal.csv and comparison plots. Exit status 0 only for "
    "a verified optimum; 1 for infeasible or failed; 2 for bad input."
)


def add_problem_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by ``optimize`` and ``pareto``."""
    p.add_argument("--objective", metavar="NAME", default=None,
                   help="wrms (ISO Wk r.m.s. seat acceleration, m/s^2; default) | vdv (m/s^1.75) | "
                        "rms (unweighted, m/s^2) | tire-load (r.m.s. dynamic tyre force, N) | "
                        "weighted:wrms=1,tire-load=0.001")
    p.add_argument("--design", metavar="b1,b2,k1,k2", default=None,
                   help="parameters to tune (default: every tunable parameter of the model); also the "
                        "nonlinear elements' b1_rebound, b2_rebound (N s/m), stop_gap_compression, "
                        "stop_gap_rebound (m), stop_k (N/m), curve_rebound_scale, curve_compression_scale")
    p.add_argument("--bounds", metavar="NAME=LO:HI", action="append", default=[],
                   help="bounds of a design variable in SI (N s/m, N/m, m); default 0.5x to 2x nominal "
                        "(a rebound rate: its compression rate's box; stop gaps 0.005-0.1 m, stop_k "
                        "1e4-1e6 N/m, curve scales 0.5-2)")
    p.add_argument("--limit", metavar="NAME=VALUE", action="append", default=[],
                   help="absolute limit: susp_defl (m), seat_defl (m), tire_load (ratio to static load), "
                        "lift_off (peak unloading tyre force / static load, always held below 1), "
                        "airborne_time (s off the road; with tire_lift_off = 1, where lift_off does not "
                        "apply), or r.m.s. variants susp_defl_rms, seat_defl_rms (m), tire_load_rms (ratio); "
                        "default: the nominal design's own peak")
    p.add_argument("--statistic", metavar="NAME", default=None,
                   help="record (default): measures on the scenario's finite record; stationary: "
                        "long-run r.m.s. values on its ISO 8608 road from the Lyapunov equation, peak "
                        "limits as K sigma (see --sigma)")
    p.add_argument("--sigma", metavar="K", default=None,
                   help="stationary only: a peak limit means K sigma <= limit (default 3; a Gaussian "
                        "response exceeds 3 sigma 0.27%% of the time)")
    add_scenario(p)
    add_model(p)
    add_control(p)
    p.add_argument("--config", metavar="FILE.toml", default=None,
                   help="read options from a TOML file (command-line options override it)")
    p.add_argument("--grid-rate", metavar="PER_S", type=float, default=None,
                   help="collocation intervals per second of simulated time (default 150)")
    p.add_argument("--degree", metavar="D", type=int, default=None,
                   help="Radau collocation degree (default 3)")
    add_out(p)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar optimize``."""
    add_problem_arguments(p)
    p.add_argument("--method", choices=RECORD_METHODS, default=None,
                   help="collocation (default) or shooting: SLSQP over the exact simulator (reference)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress line (iteration, objective, infeasibility) on stderr")
    p.add_argument("--start", metavar="FILE", default=None,
                   help="start from the design in FILE (a design.toml) instead of the nominal design; "
                        "its other parameters must equal the problem's. The design is a candidate "
                        "itself (a start is never lost); the global phase is off unless --global on")
    add_global_arguments(p)
    p.add_argument("--validate", metavar="K", type=int, default=None,
                   help="record statistic: simulate nominal and optimum on K unseen road seeds (the "
                        "K seeds after the training seed; default 10, 0 = off)")


def add_global_arguments(p: argparse.ArgumentParser) -> None:
    """``--starts`` and ``--global``: the global phase before the local solve."""
    p.add_argument("--starts", metavar="N", type=int, default=None,
                   help="local SLSQP solves of the global phase, from the nominal design and the best "
                        "of a Sobol screen of the bounds (default 2, at most 1000)")
    p.add_argument("--global", dest="global_phase", choices=("on", "off"), default=None,
                   help="on (default without --start): global phase first, the local solve starts from "
                        "its best candidate; off (default with --start): the local solve starts from the "
                        "nominal design or the --start design")


def load_config(args: argparse.Namespace, allow_pareto: bool = False) -> dict:
    """The ``--config`` file's content ({} without one)."""
    from ..formulation.config import load

    return load(args.config, allow_pareto) if args.config else {}


def curve_file(cfg: dict) -> str | None:
    """The damper-curve file a ``--config``'s ``[damper]`` names (None without one): an input
    of the run, never deleted by ``--overwrite``."""
    from ..formulation.dampercurve import source

    params = cfg.get("parameters")
    return source(params) if isinstance(params, dict) else None


def model_name(args: argparse.Namespace, cfg: dict) -> str:
    """``--model`` if given (an explicit command line wins), else the file's
    ``model``, else the default model."""
    from qcar.models.vehicle import DEFAULT_MODEL

    return args.model or cfg.get("model") or DEFAULT_MODEL


def spec_from_args(args: argparse.Namespace, cfg: dict | None = None, run: bool = True):
    """The :class:`optimizer.formulation.spec.ProblemSpec` of the options over the loaded
    ``--config`` ``cfg`` (every option given on the command line wins over the file), not
    yet validated: the problem, the travel limits among its parameters, and the run's
    settings (``--start``'s design as its file gives it, ``--global``, ``--starts``,
    ``--validate``).

    Only parsing happens here (command-line text to numbers, the start design's file
    read); every rule is :meth:`ProblemSpec.validate`'s. ``run=False`` leaves the run's
    settings out (``qcar pareto``: its global phase is the front's, see
    :func:`optimizer.commands.pareto.global_options`).
    """
    from ..formulation import designfile
    from ..formulation.config import spec_of
    from ..formulation.options import (
        parse_assignments,
        parse_float,
        parse_float_pair,
        parse_sets,
        scenario_fields,
    )

    cfg = cfg or {}
    spec = spec_of(cfg, str(getattr(args, "config", "") or ""))
    start_file = getattr(args, "start", None) if run else None
    # the file's own errors first (its values are checked against the problem by validate())
    start = None
    if start_file:  # a controlled design's gains (its control's) are start values too
        _, start, file_control = designfile.load(start_file, model_name(args, cfg))
        start = {**start, **file_control.vehicle_parameters()}
    phase = getattr(args, "global_phase", None) if run else None
    grid = {k: v for k, v in (("intervals_per_s", args.grid_rate), ("degree", args.degree)) if v is not None}
    arg_sigma = None if args.sigma is None else parse_float(args.sigma, "--sigma")
    return spec.merged(
        model=args.model, scenario=scenario_fields(args) or None, objective=args.objective,
        design=args.design,
        bounds={k: parse_float_pair(v, f"--bounds {k}")
                for k, v in parse_assignments(args.bounds, "--bounds").items()} or None,
        limits={k: parse_float(v, f"--limit {k}")
                for k, v in parse_assignments(args.limit, "--limit").items()} or None,
        method=getattr(args, "method", None),
        grid=grid or None, statistic=args.statistic, sigma=arg_sigma, control=args.control,
        # [parameters], --set and --damper-curve, the travel limits (rattle_space) among them:
        # validate() splits them
        parameters=parse_sets(args) or None,
        start=start, start_file=str(start_file) if start_file else None,
        global_phase=None if phase is None else phase == "on",
        starts=getattr(args, "starts", None) if run else None,
        validation_seeds=getattr(args, "validate", None) if run else None)


def read_spec(args: argparse.Namespace, allow_pareto: bool = False):
    """The one pass over the command line and its ``--config``: ``(validated spec, config)``.

    The spec holds the problem and the run alike (start, global phase, travel limits,
    unseen seeds), every rule checked by :meth:`ProblemSpec.validate` before any work;
    the config's ``[pareto]`` table is the front's (:func:`optimizer.commands.pareto.settings`).
    """
    cfg = load_config(args, allow_pareto)
    return spec_from_args(args, cfg).validate(), cfg


def findings(prob, doc: dict, rattle: dict[str, float]) -> list:
    """Validity findings of a run: sampling, and lift-off / rattle of nominal and optimum."""
    from qcar.models import validity

    out = validity.sampling(prob.scenario)
    out += validity.from_measures(prob.nominal, rattle, "nominal design: ")
    if doc.get("status") == "optimal":
        out += validity.from_measures(doc["measures"]["optimal"], rattle, "optimal design: ")
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``qcar optimize``."""
    import sys

    from qcar.models import validity

    from ..execution import progress
    from ..formulation import designfile
    from ..formulation.problem import resolve
    from ..optimization import validation
    from ..optimization.bound import METHOD as BOUND_METHOD
    from ..optimization.bound import is_bound
    from ..optimization.bound import solve as solve_bound
    from ..optimization.driver import optimize
    from ..outputs import figureworker
    from ..outputs.output import OutputDir, default_out, versions
    from ..outputs.writers import improvement_table, optimum_document, write_optimize_files
    from ..solvers.methods import grid_of
    from ..solvers.solution import is_active

    spec, cfg = read_spec(args)  # every option and rule, before any work
    prob, method, start = resolve(spec, bound=True), spec.method, spec.start  # optimize solves a bound
    bound = is_bound(prob)
    if bound:
        method = BOUND_METHOD
    out_dir = args.out if args.out is not None else default_out("optimize")
    inputs = input_files(args, curve_file(cfg))
    with OutputDir(out_dir, args.overwrite, inputs=inputs) as out:  # checked and locked first
        drawer = figureworker.renderer()
        try:  # the workers end before the folder is discarded (an interrupt, an error)
            line, report = progress.bar(f"qcar optimize ({method})", args.quiet)
            try:
                if bound:
                    res = solve_bound(prob, grid=grid_of(spec.grid), progress=report)
                else:
                    res = optimize(prob, method=method, grid=grid_of(spec.grid),
                                   validate=spec.validation_seeds, start=start, progress=report,
                                   global_phase=spec.global_phase, starts=spec.starts)
            finally:
                line.close()
            doc = optimum_document(res, versions())
            if start:
                doc["start"] = {"file": spec.start_file, "values": start, **(res.start or {})}
            shown = res.problem  # with load cases, the worst case
            found = findings(shown, doc, spec.rattle)
            doc["warnings"] = validity.records(found)
            for wline in validity.lines(found):
                sys.stderr.write(f"qcar optimize: {wline}\n")
            write_optimize_files(out, res, doc, drawer)
        finally:
            drawer.close()
        target = out.commit()
    what = (f"the best force on this record, {prob.spec.control}" if bound else ", ".join(prob.design))
    print(f"{prob.model.title}: minimise {prob.objective_spec} over {what} "
          f"({method}, {res.nlp_variables} variables, {res.iterations} iterations, {res.wall_s:.2f} s)")
    print(improvement_table(doc))
    if bound and res.ok:
        c = doc["control"]
        print(f"actuator: force r.m.s. {c['force_rms']:.4g} N, peak {c['force_peak']:.4g} N; mean power "
              f"{c['power_mean']:.4g} W, energy supplied {c['energy_supplied_J']:.4g} J, net "
              f"{c['energy_net_J']:.4g} J (P = -d v)")
    if prob.cases:
        holds = "holds" if doc["status"] == "optimal" else "must hold"  # not a claim about a failed run
        print(f"{len(prob.cases)} load cases, {prob.aggregate} of the objective; every limit {holds} in "
              f"every case; the objective row is their {prob.aggregate}, the constraint rows are the "
              f"worst case's, {doc['worst_case']}:")
        for c in doc["scenarios"]:
            o = c["objective"]
            opt = f"{o['optimal']:.5g}" if o["optimal"] is not None else "-"
            print(f"  {c['name']:<30s} weight {c['weight']:g}: {o['nominal']:.5g} -> {opt}; active: "
                  + (", ".join(k["name"] for k in c["constraints"]
                               if k["optimal"] is not None and is_active(k["optimal"], k["limit"]))
                     or "none"))
    if prob.statistic == "stationary":
        st, chk = doc["statistic"], doc["verification"]["simulation"]
        worst = max(v["rel_error"] for d in chk["designs"] for v in d.values())
        print(f"stationary statistic: ISO 8608 class {st['road_class']} at "
              f"{shown.scenario.speed_kmh:g} km/h; "
              f"peak limits are {st['sigma']:g} sigma (Gaussian exceedance "
              f"{100 * st['exceedance_probability']:.3g}%)")
        print(f"verification: numpy Lyapunov {doc['verification']['objective_resimulated']:.6g}, "
              f"NLP {doc['verification']['objective_solver']:.6g}; a {chk['duration_s']:g} s exact "
              f"simulation (one road period) agrees within {100 * worst:.2f}% "
              f"({'ok' if chk['ok'] else 'NOT within'} {100 * chk['tolerance']:g}%)")
    else:
        print(f"verification: re-simulated objective {doc['verification']['objective_resimulated']:.6g}, "
              f"solver {doc['verification']['objective_solver']:.6g} "
              f"(rel. difference {100 * doc['verification']['rel_error']:.3f}%)")
    val = doc.get("validation")
    if val and "skipped" not in val:
        print(validation.summary_line(val))
        for wline in validation.warning_lines(val):
            sys.stderr.write(f"qcar optimize: warning: {wline}\n")
    if not res.ok:
        sys.stderr.write(f"qcar optimize: {res.status}: {res.message}\n")
        print(f"wrote {target}/optimum.json (status {res.status}), nominal.csv, report.html and report.md; "
              "no optimum")
        return 1
    if bound:
        print(f"status: optimal; wrote {target}/optimum.json, nominal.csv, optimal.csv (with "
              "actuator_force), actuator_force.csv, report.html, report.md and plots")
        return 0
    best = shown.params_for(res.values)
    # every parameter that differs from the model's nominal: the design from a plain command line
    changed = tuple(n for n in prob.model.parameters if best[n] != prob.model.nominal[n])
    # and the nonlinear elements' numbers (a damper table is given by --damper-curve, not --set)
    gains = () if shown.control.passive else tuple(shown.control.vehicle_parameters())
    changed = changed + tuple(n for n, v in best.items() if n not in prob.model.parameters
                              and n != "damper_curve" and n not in gains)
    if gains:  # the tuned law's gains are its spec's
        options = [designfile.set_line(best, changed)] if changed else []
        print("as options: " + " ".join([*options, f"--control {shown.control_for(res.values)}"]))
    else:
        print(f"as options: {designfile.set_line(best, changed or prob.design)}")
    print(f"status: optimal; wrote {target}/optimum.json, {designfile.NAME}, nominal.csv, optimal.csv, "
          "report.html, report.md and plots")
    return 0
