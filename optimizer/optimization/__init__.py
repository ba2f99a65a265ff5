"""One optimisation, verified: solve, re-simulate exactly, decide the status
(:mod:`.driver`), over load cases (:mod:`.multicase`), and on unseen road seeds
(:mod:`.validation`)."""
