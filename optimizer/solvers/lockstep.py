"""Many exact-simulator solves in lockstep: one batched simulation per round.

A simulation batch costs about 30 ms however few designs it holds, and about
1.2 ms more per design (the default 4 s record, measured): an SLSQP iteration
of :class:`optimizer.solvers.shooting.Shooting` simulates 9 designs (the design and
its central differences), so most of a lone solve's time is that fixed cost.
:func:`run` runs several such solves (any callables that simulate through
:class:`optimizer.solvers.shooting.Shooting`) side by side in threads and serves their
simulations in *rounds*: a round waits until every unfinished solve has asked
for its next batch, simulates all of them as one batch, and hands each its
rows. The threads only invert the control flow (scipy's SLSQP calls back for
each evaluation); they never compute at the same time.

The results do not depend on which solves share a round: every solve sees
the same numbers as alone, because the simulator treats the designs of a
batch independently (checked bit for bit in ``tests/optimizer/solvers/test_lockstep.py``), and
the rounds are formed in the order of the solves, whatever the threads'
timing. So the same inputs give the same bytes, and a front is the same for
any split of its solves into processes.
"""
from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

_LOCAL = threading.local()


class Aborted(RuntimeError):
    """Raised in a solve's thread when the round cannot go on (another solve failed)."""


@dataclass
class _Request:
    key: tuple
    model: Any
    params: dict[str, Any]
    scenario: Any
    outputs: tuple[str, ...]
    road_samples: np.ndarray | None
    rows: int
    control: Any = None  # a control law every design of the request has (None: passive)
    result: Any = None
    ready: bool = False


@dataclass
class Stats:
    """What a :func:`run` did.

    Attributes
    ----------
    rounds : int
        Batched simulations (one per round and kind of request).
    designs : int
        Designs simulated in all.
    largest : int
        Designs in the largest batch.
    batches : list of int
        Designs in each batch, in order.
    """

    rounds: int = 0
    designs: int = 0
    largest: int = 0
    batches: list[int] = field(default_factory=list)


class _Rounds:
    """The coordinator: collects the requests of a round and serves them."""

    def __init__(self, count: int, stats: Stats) -> None:
        self.cond = threading.Condition()
        self.pending: dict[int, _Request] = {}
        self.alive = count
        self.aborted = False
        self.stats = stats

    def request(self, index: int, req: _Request):
        with self.cond:
            if self.aborted:
                raise Aborted("the other solves of this round stopped")
            self.pending[index] = req
            self.cond.notify_all()
            while not req.ready:
                self.cond.wait()
                if self.aborted and not req.ready:
                    raise Aborted("the other solves of this round stopped")
            return req.result

    def done(self) -> None:
        with self.cond:
            self.alive -= 1
            self.cond.notify_all()

    def serve(self, simulate: Callable) -> bool:
        """Wait for a full round and simulate it; False once every solve has ended."""
        with self.cond:
            while len(self.pending) < self.alive and not self.aborted:
                self.cond.wait()
            if not self.alive or self.aborted:
                return False
            batch = [self.pending[i] for i in sorted(self.pending)]
            self.pending.clear()
        # simulate outside the lock: the threads are all waiting anyway
        groups: dict[tuple, list[_Request]] = {}
        for r in batch:
            # the same scenario, model and outputs share a batch; road samples are
            # compared by value (each Shooting computes its own copy of the same samples)
            key = r.key
            while key in groups and not _same_road(groups[key][0].road_samples, r.road_samples):
                key = (*key, "other")
            groups.setdefault(key, []).append(r)
        results = {}
        for reqs in groups.values():
            sim = _simulate_many(simulate, reqs)
            start = 0
            for r in reqs:
                results[id(r)] = _rows(sim, start, start + r.rows)
                start += r.rows
            n = start
            self.stats.rounds += 1
            self.stats.designs += n
            self.stats.largest = max(self.stats.largest, n)
            self.stats.batches.append(n)
        with self.cond:
            for r in batch:
                r.result, r.ready = results[id(r)], True
            self.cond.notify_all()
        return True

    def abort(self) -> None:
        with self.cond:
            self.aborted = True
            self.cond.notify_all()


def _same_road(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def _simulate_many(simulate: Callable, reqs: Sequence[_Request]):
    """One simulation of every request's designs (parameters stacked in order)."""
    first = reqs[0]
    kw = {} if first.control is None else {"control": first.control}
    if len(reqs) == 1:
        return simulate(first.model, first.params, first.scenario, first.outputs, first.road_samples, **kw)
    from qcar.models.nonlinear import SHARED_PARAMETERS

    keys = dict.fromkeys(k for r in reqs for k in r.params)
    # the elements every design shares (a damper table, lift-off) are the same in every request
    params = {k: (first.params[k] if k in SHARED_PARAMETERS else
                  np.concatenate([np.broadcast_to(np.asarray(r.params[k], float), (r.rows,))
                                  for r in reqs])) for k in keys}
    return simulate(first.model, params, first.scenario, first.outputs, first.road_samples, **kw)


def _rows(sim, lo: int, hi: int):
    """The rows ``lo:hi`` of a batched :class:`models.linear.Simulation`."""
    from qcar.models.nonlinear import rows_of

    return rows_of(sim, lo, hi)


def simulate(model, params: Mapping[str, Any], scenario, outputs: tuple[str, ...],
             road_samples: np.ndarray | None = None, control=None):
    """:func:`models.linear.simulate` of a batch, shared with the round when called
    from a solve that :func:`run` started (else simulated here, at once); ``control``: a
    control law (:mod:`models.control`) every design of the batch has (requests of different
    laws are never batched together)."""
    from qcar.models.nonlinear import simulate as direct

    state = getattr(_LOCAL, "state", None)
    if state is None:
        if control is not None:
            return direct(model, params, scenario, outputs, road_samples, control=control)
        return direct(model, params, scenario, outputs, road_samples)

    rounds, index = state
    from qcar.models.nonlinear import SHARED_PARAMETERS

    # designs in the request (a damper table every design shares is not one per design)
    rows = max([np.size(v) for k, v in params.items() if k not in SHARED_PARAMETERS] + [1])
    key = (id(model), id(scenario), tuple(outputs), None if control is None else str(control))
    req = _Request(key, model, dict(params), scenario, tuple(outputs), road_samples, rows, control)
    return rounds.request(index, req)


def run(solves: Sequence[Callable[[], T]], stats: Stats | None = None) -> list[T]:
    """Run ``solves`` (callables without arguments) in lockstep; their results, in order.

    Every simulation a solve makes through :func:`simulate` (as
    :class:`optimizer.solvers.shooting.Shooting` does) joins the round's batch. A solve
    that raises stops the others (they raise :class:`Aborted`), and its
    exception is raised here; so is a ``KeyboardInterrupt`` of this thread.

    Parameters
    ----------
    solves : sequence of callable
        The solves; each is called once, in a thread of its own.
    stats : Stats, optional
        Filled with the rounds and batch sizes.

    Returns
    -------
    list
        Each solve's return value.
    """
    from qcar.models.nonlinear import simulate as direct

    if len(solves) <= 1:  # nothing to share a round with
        return [s() for s in solves]
    rounds = _Rounds(len(solves), Stats() if stats is None else stats)
    out: list[Any] = [None] * len(solves)
    errors: dict[int, BaseException] = {}

    def worker(i: int, fn: Callable[[], T]) -> None:
        _LOCAL.state = (rounds, i)
        try:
            out[i] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            errors[i] = exc
            rounds.abort()
        finally:
            rounds.done()

    threads = [threading.Thread(target=worker, args=(i, fn), daemon=True, name=f"lockstep-{i}")
               for i, fn in enumerate(solves)]
    for t in threads:
        t.start()
    try:
        while not rounds.aborted and rounds.serve(direct):
            pass
    except BaseException:
        rounds.abort()
        raise
    finally:
        for t in threads:
            t.join(timeout=None if not rounds.aborted else 5.0)
    first = [errors[i] for i in sorted(errors) if not isinstance(errors[i], Aborted)]
    if first:
        raise first[0]
    if errors:
        raise next(iter(errors.values()))
    return out
