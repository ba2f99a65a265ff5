"""What a method's solve returns: one :class:`Solution` type for every method."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Solution:
    """Raw result of one solve, before verification.

    Attributes
    ----------
    success : bool
        The solver reports convergence.
    status : str
        The solver's own status text.
    values : dict
        Design parameters (SI).
    measures : dict
        Objective terms and constraints as the method evaluates them.
    objective : float
        The weighted objective (the method's value).
    iterations : int
        Solver iterations.
    wall_s : float
        Wall time of the solve (s).
    w, lam_x, lam_g : ndarray or None
        Primal point and multipliers of an NLP (collocation), for warm starts;
        None for methods without them.
    constraint_activity : dict
        Sum of |multipliers| per constraint, where the method has them.
    evaluations : int
        Designs simulated by the method itself (shooting), else 0.
    """

    success: bool
    status: str
    values: dict[str, float]
    measures: dict[str, float]
    objective: float
    iterations: int
    wall_s: float
    w: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)
    constraint_activity: dict[str, float] = field(default_factory=dict)
    evaluations: int = 0
