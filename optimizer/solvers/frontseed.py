"""Seeding the points of a front from the global phase's cloud of screened designs.

An epsilon-constraint sweep that only warm-starts each point from its chain
neighbour follows one basin along the whole front: where the feasible set
falls apart (the peak limits make it rugged), the chain stays in a worse
window, and at the tight end its collocation optimum can sit on a limit that
the exact simulator reads higher, so back-off fails. The global phase's Sobol
screen (:func:`optimizer.solvers.globalsearch.screen_cloud`) already holds a cloud of
designs with every exact measure; for each point this module

1. picks the best few cloud designs under that point's own limits (within
   them by objective, then the rest by excess; none closer than
   :data:`optimizer.solvers.globalsearch.MIN_DISTANCE` of the bound range to another
   start), plus any designs the caller adds (the point's own collocation
   optimum, its neighbour's);
2. polishes each with SLSQP over the exact simulator
   (:class:`optimizer.solvers.shooting.Shooting`, per-sample peak constraints: a
   converged polish holds every limit on exact re-simulation);
3. returns the candidates best first (:func:`optimizer.solvers.globalsearch.best_first`).

The sweep keeps the better of its own verified point and the best candidate
that holds the point's limits within the status tolerance.

:func:`tightest_exact` finds the tight end of a front on the exact simulator
(the epigraph problem ``min e`` s.t. ``|s_k| <= e`` at every sample, the other
limits per sample, SLSQP). The collocation epigraph solve sees the peaks at its
collocation points only, with NLP limits calibrated at the loose end: measured
on the default ``susp_defl`` front, its tight end (0.0143176 m) needs 0.3-1.2 %
more tyre load than the true limit at the stiff tight-end designs, so the first
points could not be backed off to strict feasibility.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from functools import partial

import numpy as np

from ..formulation.problem import DesignProblem
from . import lockstep
from .backoff import margins, over
from .globalsearch import Candidate, Cloud, best_first, local_solve
from .shooting import Shooting, slsqp

#: Designs of the global phase's screen when it seeds a front (one batch, ~0.5 s).
SCREEN = 256
#: Cloud designs polished per point (besides the caller's own starts).
SEEDS = 1
#: Relative improvement below which a candidate does not replace a verified point.
BETTER = 1e-9


def starts_for(cloud: Cloud, problem: DesignProblem, limits: Mapping[str, float], count: int = SEEDS,
               extra: Sequence[Mapping[str, float]] = ()) -> list[tuple[dict[str, float], str]]:
    """The starts of one point: ``extra`` designs first (source ``given``), then up to
    ``count`` cloud designs best under ``limits`` (source ``cloud``), none near another.

    Parameters
    ----------
    cloud : Cloud
        Screened designs; its measures must include every limit in ``limits``.
    problem : DesignProblem
        The problem (objective, design variables, bounds).
    limits : mapping
        The point's own limits (constraint name -> value in its unit).
    count : int
        Cloud designs at most.
    extra : sequence of mapping
        Designs (SI) to start from as well, e.g. the point's collocation optimum.

    Returns
    -------
    list of (design, source)
        Designs as {name: value} (SI).
    """
    names = problem.design
    given = [{n: float(d[n]) for n in names} for d in extra
             if all(np.isfinite(float(d.get(n, np.nan))) for n in names)]
    taken = [np.array([d[n] for n in cloud.names]) for d in given]
    picked = cloud.ranked(problem.objective, limits, count, problem.bounds, taken)
    return [(d, "given") for d in given] + [(cloud.design(i), "cloud") for i in picked]


def polish(problem: DesignProblem, limits: Mapping[str, float],
           starts: Sequence[tuple[Mapping[str, float], str]]) -> list[Candidate]:
    """SLSQP over the exact simulator under ``limits`` from each start; best first.

    Parameters
    ----------
    problem : DesignProblem
        The problem; its own limits are replaced by ``limits`` for these solves.
    limits : mapping
        The point's limits (the true ones: the polish sees every simulator sample).
    starts : sequence of (design, source)
        As :func:`starts_for` returns them.

    Returns
    -------
    list of Candidate
        One per start, best first (within the limits by objective, then by excess).
    """
    if not starts:
        return []
    own = dataclasses.replace(problem, limits=dict(limits))
    # side by side, one batched simulation a round (optimizer.solvers.lockstep)
    return best_first(lockstep.run([partial(local_solve, own, Shooting(own), dict(d), src)
                                    for d, src in starts]))


def polish_task(task: tuple[DesignProblem, Mapping[str, float], Sequence]) -> list[Candidate]:
    """:func:`polish` of one ``(problem, limits, starts)`` task (for an executor's map)."""
    return polish(*task)


def improve(problem: DesignProblem, cloud: Cloud, limits: Sequence[Mapping[str, float]],
            designs: Sequence[Mapping[str, float]], verified: Sequence[float | None], tolerance: float,
            mapper: Callable = map, count: int = SEEDS) -> list[Candidate | None]:
    """Seeded candidates for the points of a front, by increasing trade-off limit.

    Every point is polished from the ``count`` best cloud designs under its own
    limits; a point that did not verify also from its own design and its tighter
    neighbour's (both near its limits: a polish there usually reaches a strictly
    feasible design where back-off could not).

    Parameters
    ----------
    problem : DesignProblem
        The problem.
    cloud : Cloud
        The global phase's screened designs (their measures include every limit).
    limits : sequence of mapping
        Each point's own limits.
    designs : sequence of mapping
        Each point's design (SI).
    verified : sequence of float or None
        Each point's verified (re-simulated) objective, ``None`` if it did not verify.
    tolerance : float
        Relative excess accepted on re-simulation (the status rule's).
    mapper : callable
        ``mapper(polish_task, tasks)``: the builtin ``map``, or an executor's.
    count : int
        Cloud designs per point.

    Returns
    -------
    list of Candidate or None
        Per point, the best polished candidate that holds its limits within
        ``tolerance`` and beats its verified objective (any such candidate for a
        point that did not verify); ``None`` where there is none.
    """
    tasks = []
    for k, (own, design, obj) in enumerate(zip(limits, designs, verified)):
        extra = [] if obj is not None else [design] + ([designs[k - 1]] if k else [])
        tasks.append((problem, dict(own), starts_for(cloud, problem, own, count, extra)))
    out: list[Candidate | None] = []
    for (_, own, _), cands, obj in zip(tasks, mapper(polish_task, tasks), verified):
        held = [c for c in cands if c.solution.success and not over(c.solution.measures, own, tolerance)]
        ok = held and (obj is None or held[0].objective < obj * (1 - BETTER))
        out.append(held[0] if ok else None)
    return out


def carry_tighter(verified: Sequence[float | None]) -> list[int | None]:
    """For points by increasing trade-off limit (the other limits equal), the index of
    the best tighter point whose verified objective beats the point's (``None``: none).

    A design that holds a tighter limit holds every looser one, so no point of a
    front needs to be worse than a tighter one: this removes the local optima that
    show as a rise of the objective along the front, without a solve.
    """
    out: list[int | None] = []
    best: int | None = None
    for k, obj in enumerate(verified):
        out.append(best if best is not None and (obj is None or verified[best] < obj * (1 - BETTER))
                   else None)
        if obj is not None and (best is None or obj < verified[best]):
            best = k
    return out


def seed_point(problem: DesignProblem, cloud: Cloud, limits: Mapping[str, float], count: int = SEEDS,
               extra: Sequence[Mapping[str, float]] = ()) -> list[Candidate]:
    """:func:`polish` from :func:`starts_for`: the candidates of one point, best first."""
    return polish(problem, limits, starts_for(cloud, problem, limits, count, extra))


def tightest_exact(problem: DesignProblem, limits: Mapping[str, float], tradeoff: str,
                   start: Mapping[str, float], max_iter: int = 100) -> tuple[float, dict[str, float], bool]:
    """Smallest ``tradeoff`` measure that the other ``limits`` and the bounds allow, exactly.

    The epigraph problem on the exact simulator: minimise ``e`` over the design
    and ``e`` subject to ``|s_k| <= e * scale`` at every sample of the trade-off's
    signal (one constraint of the r.m.s. for an r.m.s. trade-off) and every other
    limit per sample, as :class:`optimizer.solvers.shooting.Shooting` imposes them; SLSQP
    from ``start``.

    Parameters
    ----------
    problem : DesignProblem
        The problem (objective unused).
    limits : mapping
        The other constraints' limits (a ``tradeoff`` entry is ignored).
    tradeoff : str
        The swept constraint.
    start : mapping
        Design (SI) to start from, e.g. the collocation epigraph optimum.
    max_iter : int
        SLSQP iterations at most.

    Returns
    -------
    (value, design, ok)
        The trade-off measure of the design found (re-simulated, in the
        trade-off's unit), the design (SI), and whether SLSQP converged by the
        status rule (:func:`optimizer.solvers.shooting.slsqp`) with every other limit
        held on exact re-simulation (relative excess <= 1e-6).
    """
    from scipy.optimize import minimize

    others = {c: float(v) for c, v in limits.items() if c != tradeoff}
    scale = max(float(problem.nominal[tradeoff]), 1e-12)
    # the trade-off first: its block of constraints leads the vector
    sh = Shooting(dataclasses.replace(problem, limits={tradeoff: scale, **others}))
    n = len(problem.design)
    lb, ub = (np.array([problem.bounds[d][k] for d in problem.design]) / sh.scale for k in (0, 1))
    theta0 = np.clip(np.array([start.get(d, problem.base[d]) for d in problem.design]) / sh.scale, lb, ub)
    only = Shooting(dataclasses.replace(problem, limits={tradeoff: scale}))
    block = only._f_and_c(theta0[None, :])[1].shape[1]

    def cons(z):
        c = sh._evaluate(z[:n])[2]
        return np.concatenate([c[:block] + z[n] - 1.0, c[block:]])

    def jac(z):
        dc = sh._evaluate(z[:n])[3]
        col = np.zeros((dc.shape[0], 1))
        col[:block] = 1.0
        return np.hstack([dc, col])

    e0 = 1.0 - float(np.min(sh._evaluate(theta0)[2][:block]))

    def run(z0):
        return minimize(lambda z: z[n], z0, jac=lambda z: np.eye(n + 1)[n], method="SLSQP",
                        bounds=[*zip(lb, ub), (1e-9, None)],
                        constraints=[{"type": "ineq", "fun": cons, "jac": jac}],
                        options={"maxiter": max_iter, "ftol": 1e-12})

    def merit(z):
        z = np.append(np.clip(z[:n], lb, ub), z[n])
        return float(z[n]), float(max(0.0, -np.min(cons(z))))

    # converged by the status rule (SLSQP's exit mode 8 re-checked by a restart), not by
    # scipy's flag alone; held: the other limits on the design's exact re-simulation
    res, ok, _ = slsqp(run, np.append(theta0, e0), merit)
    theta = np.clip(res.x[:n], lb, ub)
    meas = dict(zip(sh.names, sh._measures(theta[None, :])[0].tolist()))
    design = {d: float(theta[i] * sh.scale[i]) for i, d in enumerate(problem.design)}
    held = all(-m <= 1e-6 for m in margins(meas, others).values())
    return float(meas[tradeoff]), design, ok and held


def tightest(problem: DesignProblem, cloud: Cloud | None, limits: Mapping[str, float], tradeoff: str,
             extra: Sequence[Mapping[str, float]] = (), count: int = SEEDS
             ) -> tuple[float, dict[str, float]] | None:
    """:func:`tightest_exact` from ``extra`` and the ``count`` cloud designs with the
    smallest ``tradeoff`` measure under the other ``limits``; the smallest held
    result as ``(value, design)``, or ``None`` if no start ended within the limits."""
    others = {c: v for c, v in limits.items() if c != tradeoff}
    starts = [d for d, _ in starts_for(cloud, dataclasses.replace(problem, objective=((tradeoff, 1.0),)),
                                       others, count, extra)] if cloud is not None else list(extra)
    best = None
    # side by side, one batched simulation a round (optimizer.solvers.lockstep)
    for value, design, ok in lockstep.run([partial(tightest_exact, problem, others, tradeoff, d)
                                          for d in starts]):
        if ok and (best is None or value < best[0]):
            best = (value, design)
    return best
