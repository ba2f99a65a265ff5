"""The problem's formulation: what a user asks for and what it resolves to.

The specification (:mod:`.spec`), its sources (:mod:`.options` on the command line,
:mod:`.config` TOML files, :mod:`.designfile`), the resolved :mod:`.problem`, its
:mod:`.objectives`, load cases (:mod:`.scenarios`), the stationary :mod:`.statistic`,
the :mod:`.bounds` check and the input :mod:`.errors`. Nothing here solves.
"""
