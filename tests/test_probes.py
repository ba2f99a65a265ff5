"""Regressions found by the second round of hostile probes (h15): each test failed
before its fix."""
import os

import pytest
from qcar.optimizer.cli import main
from test_safety import QUICK, one_line_error
from test_safety_folders import no_simulation  # noqa: F401  (a fixture)


@pytest.mark.parametrize("absolute", [False, True])
def test_an_out_path_longer_than_the_kernel_takes_is_bad_input(tmp_path, capsys, monkeypatch,
                                                               no_simulation, absolute):  # noqa: F811
    # every name fits (200 bytes), the whole path does not (PATH_MAX 4096): it was
    # "internal error: [Errno 36] File name too long", exit 1
    monkeypatch.chdir(tmp_path)
    target = "/".join(["d" * 200] * 25)
    if absolute:
        target = str(tmp_path / target)
    for cmd in (["simulate"], ["optimize", "--method", "shooting"]):
        assert main([*cmd, *QUICK, "--out", target]) == 2
        one_line_error(capsys, "--out", "bytes long")
    assert os.listdir(tmp_path) == []
