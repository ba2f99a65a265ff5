"""optimizer.sobol against scipy.stats.qmc.Sobol, the peer library whose points it reproduces."""
import json
import subprocess
import sys

import numpy as np
import pytest
from qcar.optimizer.sobol import scrambled_sobol


@pytest.mark.parametrize("d", [1, 2, 4, 9])
@pytest.mark.parametrize("m", [0, 1, 6, 10])
@pytest.mark.parametrize("seed", [0, 7])
def test_points_equal_scipy_qmc_sobol_bit_for_bit(d, m, seed):
    from scipy.stats import qmc

    ref = qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)
    np.testing.assert_array_equal(scrambled_sobol(d, m, seed), ref)


def test_points_are_a_net_in_every_dimension():
    # a (0, m, 1)-net per coordinate: each of the 2^m equal cells holds exactly one point
    pts = scrambled_sobol(5, 7, 3)
    for j in range(5):
        assert np.array_equal(np.sort(np.floor(pts[:, j] * 128).astype(int)), np.arange(128))


def test_global_phase_imports_no_scipy_stats():
    code = ("from qcar.optimizer.problem import resolve\nfrom qcar.optimizer.spec import ProblemSpec\n"
            "from qcar.optimizer.globalsearch import search\n"
            "search(resolve(ProblemSpec()), starts=2, screen=8)\n"
            "import sys, json; print(json.dumps(sorted(sys.modules)))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    mods = set(json.loads(r.stdout.strip().splitlines()[-1]))
    assert "scipy.stats" not in mods and "scipy.optimize" in mods  # SLSQP is still scipy's
