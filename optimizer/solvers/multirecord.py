"""Record load cases: one collocation NLP with a trajectory block per scenario.

Each case's transcription (:class:`optimizer.solvers.collocation.Transcription`,
its own road, speed, duration and vehicle) keeps its banded block of
variables and constraints; the blocks are stacked into one NLP and their
design copies tied together by ``theta_k = theta_1`` on the first interval,
so the design is shared and every case's constraints hold at every one of its
collocation points. Objectives combine as the weighted mean of the cases'
physical objectives, or the worst case through an epigraph variable ``t``.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..execution.process import deferred
from .collocation import IPOPT_OPTIONS, Solution, Transcription
from .solution import converged


class RecordCases:
    """The stacked collocation NLP of a problem's load cases.

    Parameters
    ----------
    problem : DesignProblem
        With ``cases`` and ``statistic == "record"``.
    grid : Grid, optional
        Collocation grid, the same for every case. Each case's limits are its
        own (by default its nominal design's exact peaks).
    """

    def __init__(self, problem, grid) -> None:
        t0 = time.perf_counter()
        self.problem = problem
        self.trs = [Transcription(lc.problem, grid) for lc in problem.cases]
        self.limits = []
        for lc in problem.cases:
            self.limits.append(dict(lc.problem.limits))
        self.grid = self.trs[0].grid
        np_ = len(problem.design)
        weights = np.array([lc.weight for lc in problem.cases], float)
        xs = [tr.nlp["x"] for tr in self.trs]
        # physical objective of each case: the transcription's scaled objective times its nominal
        f_phys = [tr.nlp["f"] * tr.f_nom for tr in self.trs]
        f_nom = np.array([tr.f_nom for tr in self.trs])
        self.f_ref = float(f_nom.max() if problem.aggregate == "max" else weights @ f_nom / weights.sum())
        g = [tr.nlp["g"] for tr in self.trs]
        lbg = [tr.lbg for tr in self.trs]
        ubg = [tr.ubg for tr in self.trs]
        for x in xs[1:]:
            g.append(x[:np_] - xs[0][:np_])
            lbg.append(np.zeros(np_))
            ubg.append(np.zeros(np_))
        lbx = [tr.lbw for tr in self.trs]
        ubx = [tr.ubw for tr in self.trs]
        x0 = [tr.w_nominal for tr in self.trs]
        self.sizes = [int(x.numel()) for x in xs]
        if problem.aggregate == "max":
            t = ca.MX.sym("t")
            xs.append(t)
            for f in f_phys:
                g.append(f / self.f_ref - t)
                lbg.append(np.array([-np.inf]))
                ubg.append(np.zeros(1))
            obj = t
            lbx.append(np.zeros(1))
            ubx.append(np.array([np.inf]))
            x0.append(np.array([f_nom.max() / self.f_ref * 1.0001]))
        else:
            obj = sum(float(w) * f for w, f in zip(weights, f_phys)) / weights.sum() / self.f_ref
        x = ca.vertcat(*xs)
        gg = ca.vertcat(*g)
        self._nlp = {"x": x, "f": obj, "g": gg, "p": ca.vertcat(*[tr.nlp["p"] for tr in self.trs])}
        self.solver = ca.nlpsol("colloc_cases", "ipopt", self._nlp, IPOPT_OPTIONS)
        self.lbw, self.ubw = np.concatenate(lbx), np.concatenate(ubx)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.w_nominal = np.concatenate(x0)
        self.nlp_variables = int(x.numel())
        self.nlp_constraints = int(gg.numel())
        self.build_s = time.perf_counter() - t0

    def blocks(self, w: np.ndarray) -> list[np.ndarray]:
        """The decision vector split into the cases' blocks."""
        edges = np.cumsum([0, *self.sizes])
        return [w[a:b] for a, b in zip(edges[:-1], edges[1:])]

    def case_measures(self, w: np.ndarray) -> list[dict[str, float]]:
        """Per case, the collocation values of its objective terms and constraints."""
        return [tr.measure(b) for tr, b in zip(self.trs, self.blocks(w))]

    def solve(self) -> Solution:
        """Solve for every case's limits from the nominal design.

        As :meth:`optimizer.collocation.Transcription.solve`: while the solution lies farther
        than :data:`optimizer.start_state.RADIUS` from the start-state models' centre, the models
        are re-centred there and the NLP solved again from that solution (at most
        :data:`~optimizer.start_state.MAX_RECENTRES` times; iterations and wall time add up).
        A linear car's start state is nearly quadratic in the design, a nonlinear car's is not:
        without re-centring a dual-rate optimum 1.6x from nominal read its deflection peak 1.7%
        low."""
        from .start_state import MAX_RECENTRES, RADIUS

        tr = self.trs[0]
        w, iterations, wall = self.w_nominal, 0, 0.0
        centre = tr.theta_nominal
        for attempt in range(MAX_RECENTRES + 1):
            p = np.concatenate([t.parameters(lim, centre) for t, lim in zip(self.trs, self.limits)])
            t0 = time.perf_counter()
            with deferred():  # a Ctrl-C is raised once IPOPT returns (no CasADi warning)
                res = self.solver(x0=w, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg, p=p)
            wall += time.perf_counter() - t0
            stats = self.solver.stats()
            iterations += int(stats.get("iter_count", -1))
            w = np.asarray(res["x"]).reshape(-1)
            moved = np.max(np.abs(tr.start_model.centre(tr.theta_of(w)) - tr.start_model.centre(centre)))
            if (not converged("ipopt", stats.get("return_status")) or moved <= RADIUS
                    or attempt == MAX_RECENTRES or not self.problem.nonlinear):
                break  # a linear car keeps its one solve (and its bytes)
            centre = tr.theta_of(w)
        theta = tr.theta_of(w)
        values = {n: float(theta[i] * tr.scale_p[i]) for i, n in enumerate(self.problem.design)}
        per = self.case_measures(w)
        return Solution(success=converged("ipopt", stats.get("return_status")),
                        status=str(stats.get("return_status")), code=str(stats.get("return_status")),
                        values=values, measures={n: max(m[n] for m in per) for n in per[0]},
                        objective=float(res["f"]) * self.f_ref,
                        iterations=iterations, wall_s=wall, w=w,
                        lam_x=np.asarray(res["lam_x"]).reshape(-1),
                        lam_g=np.asarray(res["lam_g"]).reshape(-1))
