"""qcar drivers: CasADi transcription, optimize / pareto / study, and the CLI."""

__version__ = "0.1.0"
