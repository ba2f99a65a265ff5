"""``--control`` at the command line: bad specs and rules refused before any work, one line, exit 2."""
import pytest


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--control", "skyhok"], "unknown control law"),
    (["simulate", "--control", "active-bound"], "not a law to simulate"),
    (["simulate", "--control", "semi-active-bound:c_max=5000"], "not a law to simulate"),
    (["optimize", "--control", "lqr:force_max=-2"], "force_max must be > 0"),
    (["pareto", "--tradeoff", "susp_defl", "--control", "skyhook:c_min=9000"], "c_min must be <= c_max"),
])
def test_the_command_line_refuses_bad_specs_before_any_work(args, needle, cli, tmp_path):
    code, out, err = cli(*args, "--out", tmp_path / "o")
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
