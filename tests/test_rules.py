"""Each rule has one definition: the front ends (command line, ``--config`` file, study file,
Python API) call it, and no module restates it."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {p: p.read_text() for folder in ("optimizer", "src") for p in sorted((ROOT / folder).rglob("*.py"))}


def _restating(pattern: str, allowed: tuple[str, ...] = ()) -> list[str]:
    """``file:line`` of every source line matching ``pattern`` outside ``allowed`` files."""
    rx = re.compile(pattern)
    return [f"{p.relative_to(ROOT)}:{i}" for p, text in SOURCES.items()
            if str(p.relative_to(ROOT)) not in allowed
            for i, line in enumerate(text.splitlines(), 1) if rx.search(line.split("#")[0])]


# ------------------------------------------------------------------ active within 0.1 %
def test_active_rule_boundaries():
    from qcar.optimizer.solution import ACTIVE_RTOL, is_active

    assert ACTIVE_RTOL == 1e-3
    assert is_active(0.02, 0.02) and is_active(0.0201, 0.02)  # at or beyond the limit
    assert is_active(0.02 * (1 - 0.0009), 0.02)  # 0.09 % below: active
    assert not is_active(0.02 * (1 - 0.0011), 0.02)  # 0.11 % below: not
    assert isinstance(is_active(1.0, 1.0), bool)


def test_active_rule_is_not_restated():
    assert _restating(r"1\s*-\s*1e-3|0\.999\b|BINDS_RTOL") == []
