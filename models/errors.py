"""Input errors, in a module that imports nothing heavy.

:class:`UsageError` is every error that is the user's input: the CLI reports
it in one line with exit status 2, and the Python API raises it (exported as
``qcar.UsageError``). It lives here, in the physics layer, so that the
models' own input errors (:class:`ParameterError`, :class:`RoadError`,
:class:`ScenarioError`) are usage errors too, while ``models/`` never imports
the optimizer; :mod:`optimizer.formulation.errors` re-exports it. The module stays apart
from the modules that raise these (parameters, road, scenario import numpy),
so that catching them costs no start-up time. Each is re-exported where it
is raised.
"""
from __future__ import annotations


class UsageError(ValueError):
    """Bad input from the user: an option, a file or a value."""


class ParameterError(UsageError):
    """A vehicle parameter is unknown, non-finite or out of its range."""


class RoadError(UsageError):
    """A road spec or profile is malformed."""


class ScenarioError(UsageError):
    """A scenario field is out of range."""
