"""Study files: many runs of the model or the optimizer, declared once in TOML.

:func:`load_study` reads and validates a file into its cases;
:func:`run_study` runs them (locally or on Dask) and writes the outputs.
"""
from .config import KINDS, Study, load_study
from .run import run_study

__all__ = ["KINDS", "Study", "load_study", "run_study"]
