"""``qcar optimize``: tune the suspension for ride comfort under limits."""
from __future__ import annotations

import argparse

from ..options import add_model, add_scenario

DESCRIPTION = (
    "Minimise an ISO 2631-1 ride-comfort objective over b1, b2 (N s/m) and k1, k2 (N/m) by direct "
    "collocation (CasADi + IPOPT), under path constraints on peak suspension deflection (m), seat "
    "deflection (m) and tyre load ratio (-). By default each limit is the nominal design's own value "
    "on the same scenario. The optimum is re-simulated with the exact time stepper. Writes "
    "DIR/optimum.json, DIR/nominal.csv, DIR/optimal.csv and comparison plots. Exit status 0 only for "
    "a verified optimum; 1 for infeasible or failed; 2 for bad input."
)


def add_problem_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by ``optimize`` and ``pareto``."""
    p.add_argument("--objective", metavar="NAME", default=None,
                   help="wrms (ISO Wk r.m.s. seat acceleration, m/s^2; default) | vdv (m/s^1.75) | "
                        "rms (unweighted, m/s^2) | tire-load (r.m.s. dynamic tyre force, N) | "
                        "weighted:wrms=1,tire-load=0.001")
    p.add_argument("--design", metavar="b1,b2,k1,k2", default=None,
                   help="parameters to tune (default: every tunable parameter of the model)")
    p.add_argument("--bounds", metavar="NAME=LO:HI", action="append", default=[],
                   help="bounds of a design variable in SI (N s/m or N/m); default 0.5x to 2x nominal")
    p.add_argument("--limit", metavar="NAME=VALUE", action="append", default=[],
                   help="absolute limit: susp_defl (m), seat_defl (m), tire_load (ratio to static load), "
                        "or r.m.s. variants susp_defl_rms, seat_defl_rms (m), tire_load_rms (ratio); "
                        "default: the nominal design's own peak")
    add_scenario(p)
    add_model(p)
    p.add_argument("--config", metavar="FILE.toml", default=None,
                   help="read options from a TOML file (command-line options override it)")
    p.add_argument("--grid-rate", metavar="PER_S", type=float, default=None,
                   help="collocation intervals per second of simulated time (default 150)")
    p.add_argument("--degree", metavar="D", type=int, default=None,
                   help="Radau collocation degree (default 3)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: a new folder under results/)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``qcar optimize``."""
    add_problem_arguments(p)
    p.add_argument("--method", choices=("collocation", "shooting"), default=None,
                   help="collocation (default) or shooting: SLSQP over the exact simulator (reference)")
    add_global_arguments(p)


def add_global_arguments(p: argparse.ArgumentParser) -> None:
    """``--starts`` and ``--global``: the global phase before the local solve."""
    p.add_argument("--starts", metavar="N", type=int, default=None,
                   help="local SLSQP solves of the global phase, from the nominal design and the best "
                        "of a Sobol screen of the bounds (default 2)")
    p.add_argument("--global", dest="global_phase", choices=("on", "off"), default="on",
                   help="on (default): global phase first, the local solve starts from its best "
                        "candidate; off: the local solve starts from the nominal design")


def global_options(args: argparse.Namespace) -> dict:
    """``starts`` and ``global_phase`` keyword arguments of the driver, checked."""
    from ..errors import UsageError
    from ..globalsearch import DEFAULT_STARTS

    starts = DEFAULT_STARTS if args.starts is None else args.starts
    if starts < 1:
        raise UsageError(f"--starts must be >= 1, got {starts}")
    if args.starts is not None and args.global_phase == "off":
        raise UsageError("--starts needs the global phase; drop --global off")
    return {"starts": starts, "global_phase": args.global_phase == "on"}


def load_config(args: argparse.Namespace, allow_pareto: bool = False) -> dict:
    """The ``--config`` file's content ({} without one)."""
    from ..config import load

    return load(args.config, allow_pareto) if args.config else {}


def model_name(args: argparse.Namespace, cfg: dict) -> str:
    """``--model`` if given (an explicit command line wins), else the file's
    ``model``, else the default model."""
    from qcar.models.vehicle import DEFAULT_MODEL

    return args.model or cfg.get("model") or DEFAULT_MODEL


def spec_from_args(args: argparse.Namespace, cfg: dict | None = None):
    """The :class:`optimizer.spec.ProblemSpec` of the options over the loaded ``--config``
    ``cfg``: every option given on the command line wins over the file."""
    from ..config import spec_of
    from ..options import parse_assignments, scenario_fields

    spec = spec_of(cfg or {}, str(getattr(args, "config", "") or ""))
    grid = {k: v for k, v in (("intervals_per_s", args.grid_rate), ("degree", args.degree)) if v is not None}
    return spec.merged(
        model=args.model, parameters=parse_assignments(args.set, "--set") or None,
        scenario=scenario_fields(args) or None, objective=args.objective, design=args.design,
        bounds=parse_assignments(args.bounds, "--bounds") or None,
        limits=parse_assignments(args.limit, "--limit") or None,
        method=getattr(args, "method", None), grid=grid or None)


def resolve(args: argparse.Namespace, allow_pareto: bool = False, cfg: dict | None = None):
    """Merge ``--config`` (or its already loaded ``cfg``) and the options into
    (problem, method, grid, config)."""
    from ..methods import grid_of
    from ..problem import resolve as resolve_spec

    if cfg is None:
        cfg = load_config(args, allow_pareto)
    spec = spec_from_args(args, cfg).validate()
    return resolve_spec(spec), spec.method, grid_of(spec.grid), cfg


def run(args: argparse.Namespace) -> int:
    """Run ``qcar optimize``."""
    import sys

    from ..driver import optimize
    from ..output import default_out, versions
    from ..writers import improvement_table, optimum_document, write_optimize_files

    prob, method, grid, _ = resolve(args)
    gopts = global_options(args)
    out_dir = args.out or default_out("optimize")
    res = optimize(prob, method=method, grid=grid, **gopts)
    doc = optimum_document(res, versions())
    target = write_optimize_files(out_dir, res, doc)
    print(f"{prob.model.title}: minimise {prob.objective_spec} over {', '.join(prob.design)} "
          f"({method}, {res.nlp_variables} variables, {res.iterations} iterations, {res.wall_s:.2f} s)")
    print(improvement_table(doc))
    print(f"verification: re-simulated objective {doc['verification']['objective_resimulated']:.6g}, "
          f"solver {doc['verification']['objective_solver']:.6g} "
          f"(rel. difference {100 * doc['verification']['rel_error']:.3f}%)")
    if not res.ok:
        sys.stderr.write(f"qcar optimize: {res.status}: {res.message}\n")
        print(f"wrote {target}/optimum.json (status {res.status}) and nominal.csv; no optimum")
        return 1
    print(f"status: optimal; wrote {target}/optimum.json, nominal.csv, optimal.csv and plots")
    return 0
