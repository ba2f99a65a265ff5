"""Errors that the CLI reports as one line with exit status 2."""
from __future__ import annotations

import difflib
from collections.abc import Iterable

# UsageError is defined with the models' input errors (its subclasses), which models/ can import
from qcar.models.errors import ParameterError, RoadError, ScenarioError, UsageError

__all__ = ["INPUT_ERRORS", "NonFiniteResult", "ParameterError", "RoadError", "ScenarioError",
           "SolverFailure", "UsageError", "suggest"]


class SolverFailure(RuntimeError):
    """The optimizer failed or found the problem infeasible (exit status 1)."""


class NonFiniteResult(SolverFailure):
    """A result that must be finite is not (an overflow): exit status 1, nothing written."""


#: Exceptions that are the user's input, reported with exit status 2 (every one a UsageError).
INPUT_ERRORS = (UsageError,)


def suggest(key: object, valid: Iterable[object]) -> str:
    """The tail of an unknown-key message: ``" (did you mean 'X'?)"`` or the valid keys.

    A valid key that the given one starts, or that starts it (``speed`` ->
    ``speed_kmh``), beats the closest spelling (``seed``); without a close
    match the message lists every valid key. Used by every validation of
    user input (command line, config and study files, the Python API), so
    that they all answer alike.
    """
    valid = [str(v) for v in valid]
    key = str(key)
    prefixed = [v for v in valid if v.startswith(key) or key.startswith(v)]
    close = prefixed[:1] or difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else f" (valid: {', '.join(valid)})"
