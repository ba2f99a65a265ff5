"""``qcar pareto``'s options refused where they would be ignored (bad input: one line on
stderr, exit 2, nothing written)."""
from __future__ import annotations

import pytest


@pytest.mark.parametrize("option", [("--starts", "3"), ("--global", "on"), ("--global", "off")])
def test_the_stationary_front_refuses_the_global_phase_options(cli, tmp_path, option):
    """The stationary front has no global phase: --starts or --global there is an error, the
    rule optimize follows (spec.global_plan), not an option silently dropped."""
    out = tmp_path / "front"
    code, stdout, err = cli("pareto", "--statistic", "stationary", "--tradeoff", "susp_defl",
                            *option, "--quiet", "--out", out)
    assert code == 2, (stdout, err)
    assert len(err.strip().splitlines()) == 1 and option[0] in err and "stationary" in err, err
    assert "Traceback" not in err and not out.exists()


def test_optimize_refuses_the_same_options_with_the_same_rule(cli, tmp_path):
    """The same words from optimize: one rule, two front ends."""
    out = tmp_path / "opt"
    code, _, err = cli("optimize", "--statistic", "stationary", "--starts", "3", "--out", out)
    assert code == 2 and "--starts" in err and "stationary" in err and not out.exists(), err
