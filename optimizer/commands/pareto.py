"""``qcar pareto``: the trade-off front of comfort against one constraint."""
from __future__ import annotations

import argparse

from .optimize import add_global_arguments, add_problem_arguments, load_config, model_name, spec_from_args

DESCRIPTION = (
    "Trade-off front by an epsilon-constraint sweep: minimise the objective (default wrms, the ISO "
    "2631-1 Wk-weighted r.m.s. seat acceleration, m/s^2) while the limit on one trade-off measure "
    "(--tradeoff susp_defl | seat_defl (m) | tire_load (ratio to static load) | their _rms "
    "variants) is swept over --points equally spaced values; the other limits stay (default: the "
    "nominal design's own values). The range runs from the tightest feasible limit to where the "
    "constraint stops being active, unless --range LO:HI. --method shooting (default): every "
    "point by SLSQP on the exact simulator from the best design of a Sobol screen, the solves "
    "batched together; --method collocation: one collocation NLP, the limit a parameter, each "
    "point warm-started from its neighbour. Every point re-simulated with the exact time "
    "stepper. Writes DIR/pareto.csv (one row per point, dominated and failed points "
    "flagged), DIR/pareto.json and DIR/pareto.png. Exit status 0 when at least one point is "
    "verified, 1 when none is or the range cannot be found, 2 for bad input."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar pareto``."""
    p.add_argument("--tradeoff", metavar="NAME", default=None,
                   help="the constraint whose limit is swept: susp_defl, seat_defl (m), tire_load "
                        "(-), susp_defl_rms, seat_defl_rms (m), tire_load_rms (-)")
    p.add_argument("--points", metavar="N", type=int, default=None,
                   help="points on the front, >= 2 (default 15)")
    p.add_argument("--range", metavar="LO:HI", default=None,
                   help="limits of the tightest and loosest point, in the trade-off's unit "
                        "(default: found automatically)")
    p.add_argument("--jobs", metavar="N", type=int, default=None,
                   help="processes solving side by side (default 2, or 1 on one CPU); the "
                        "front is the same for any N")
    # its own dest: the front's method is not the problem spec's (optimize's) method
    p.add_argument("--method", dest="front_method", choices=("shooting", "collocation", "nsga2"),
                   default=None,
                   help="shooting (default for one record): SLSQP on the exact simulator, every limit "
                        "held exactly; collocation: IPOPT chains on one collocation NLP (the default "
                        "with load cases; --statistic stationary always uses its Lyapunov NLP); "
                        "nsga2: pymoo's NSGA-II, 10,000 evaluations, the best design it saw per point "
                        "(needs pip install 'qcar[nsga2]')")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_problem_arguments(p)
    add_global_arguments(p)


def settings(args: argparse.Namespace, cfg: dict):
    """The :class:`optimizer.pareto.settings.FrontSpec` of the sweep options over the
    ``[pareto]`` table of the loaded --config ``cfg``, validated before any work."""
    from ..formulation.options import parse_assignments, parse_float_pair
    from ..pareto.settings import FrontSpec

    table = FrontSpec.from_mapping(cfg.get("pareto") or {}, str(args.config or ""))
    front = table.merged(
        tradeoff=args.tradeoff, points=args.points,
        range=parse_float_pair(args.range, "--range") if args.range is not None else None,
        method=args.front_method or table.method or cfg.get("method"))
    limits = dict(cfg.get("limits") or {})
    limits.update(parse_assignments(args.limit, "--limit"))
    return front.validate(model_name(args, cfg), limits)


def global_options(args: argparse.Namespace, statistic: str = "record") -> dict:
    """``--global`` and ``--starts`` of the front's solves, checked and resolved by the one rule
    (:func:`optimizer.formulation.spec.global_plan`): under ``statistic`` ``stationary`` either
    option is an error (that front has no global phase), never silently ignored."""
    from ..formulation.spec import global_plan

    phase = args.global_phase
    run, starts = global_plan(None if phase is None else phase == "on", args.starts, statistic=statistic)
    return {"starts": starts, "global_phase": run}


def run(args: argparse.Namespace) -> int:
    """Run ``qcar pareto``."""
    import sys

    from .. import pareto
    from ..formulation.errors import UsageError
    from ..formulation.options import check_jobs, input_files
    from ..formulation.problem import resolve
    from ..outputs.output import OutputDir, default_out, versions
    from ..solvers.methods import grid_of
    from .optimize import curve_file

    # one pass: the config, the front's settings, the run's options, the problem's spec
    cfg = load_config(args, allow_pareto=True)
    front_spec = settings(args, cfg)
    tradeoff, points, rng = front_spec.tradeoff, front_spec.points, front_spec.range
    check_jobs(args.jobs)
    spec = spec_from_args(args, cfg, run=False).validate()
    gopts = global_options(args, spec.statistic)
    prob, grid = resolve(spec), grid_of(spec.grid)
    grid_given = args.grid_rate is not None or args.degree is not None or bool(cfg.get("grid"))
    method = pareto.front_method(front_spec.method, prob, grid_given)
    if method == "nsga2" and (args.starts is not None or args.global_phase == "off"):
        raise UsageError("--starts and --global set the global phase of --method shooting and "
                         "collocation; --method nsga2 has none")
    out_dir = args.out if args.out is not None else default_out("pareto")
    inputs = input_files(args, curve_file(cfg))
    with OutputDir(out_dir, args.overwrite, inputs=inputs) as out:  # checked and locked first
        bar, tick = pareto.progress_bar(points + (0 if rng else 2), "pareto", args.quiet)
        try:
            front = pareto.compute_front(prob, tradeoff, points, rng, method, grid, progress=tick,
                                         jobs=args.jobs, **gopts)
        finally:
            bar.close()
        target = pareto.write(front, out, versions())
    lo, hi = front.range
    how = {"shooting": f"SLSQP on the exact simulator, {front.nlp_constraints} constraints a solve",
           "nsga2": f"NSGA-II, {front.sweep.get('evaluations')} designs evaluated"}.get(
        front.method, f"{front.nlp_variables} NLP variables, built once")
    print(f"{prob.model.title}: minimise {prob.objective_spec} against {tradeoff} over "
          f"{', '.join(prob.design)}; {points} points, range {lo:.6g}..{hi:.6g} ({front.range_source}); "
          f"{how}")
    print("\n".join(pareto.summary_lines(front)))
    from qcar.models import validity

    for line in validity.lines(pareto.findings(front)):
        sys.stderr.write(f"qcar pareto: {line}\n")
    print(pareto.time_line(front))
    bad = [p for p in front.points if not p.ok]
    if bad:
        sys.stderr.write(f"qcar pareto: {len(bad)} of {points} points not verified ("
                         + ", ".join(f"#{p.index} {p.status}" for p in bad)
                         + "); they are flagged in pareto.csv\n")
    print(f"wrote {target}/pareto.csv, pareto.json, pareto.png, report.html, report.md "
          f"({len(front.front)} of {points} points on the front)")
    return 0 if len(bad) < points else 1
