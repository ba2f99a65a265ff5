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


@pytest.mark.parametrize("given", [["--grid-rate", "50"], ["--degree", "2"], ["--config", "GRID"]])
def test_a_grid_option_with_the_shooting_method_is_an_error(tmp_path, capsys, no_simulation, given):  # noqa: F811
    # --method shooting ignored --grid-rate and --degree (optimum.json: grid null), exit 0;
    # qcar pareto and the stationary statistic already refused them
    if given[-1] == "GRID":
        cfg = tmp_path / "c.toml"
        cfg.write_text("[grid]\nintervals_per_s = 50\n")
        given = ["--config", str(cfg)]
    out = tmp_path / "o"
    assert main(["optimize", *QUICK, "--method", "shooting", *given, "--out", str(out)]) == 2
    one_line_error(capsys, "collocation grid", "not shooting")
    assert not out.exists()


def test_the_api_refuses_a_grid_with_the_shooting_method():
    import qcar

    with pytest.raises(qcar.UsageError, match="collocation grid"):
        qcar.optimize(method="shooting", grid={"intervals_per_s": 50}, duration_s=1.0, lead_in_s=0.5)


@pytest.mark.parametrize("cmd", [
    ["simulate", "--road", "bump:h=0.05,l=0.5,l=1"],            # l=1 won silently
    ["simulate", "--road", "iso8608:C,dn=0.01,dn=0.02"],
    ["optimize", "--method", "shooting", "--objective", "weighted:wrms=1,wrms=2"],  # summed: 3 wrms
])
def test_a_field_or_objective_term_given_twice_is_bad_input(tmp_path, capsys, no_simulation, cmd):  # noqa: F811
    out = tmp_path / "o"
    assert main([cmd[0], *QUICK, *cmd[1:], "--out", str(out)]) == 2
    one_line_error(capsys, "twice")
    assert not out.exists()


@pytest.mark.parametrize("damage", ["folder", "fifo", "binary"])
def test_resume_refuses_a_cases_csv_that_is_not_a_readable_file(tmp_path, capsys, damage):
    # a folder named cases.csv was "internal error: Is a directory" (exit 1) after study.json
    # had been rewritten; undecodable bytes were an internal UnicodeDecodeError
    from conftest import grid_study
    from test_safety import snapshot

    f = tmp_path / "g.toml"
    f.write_text(grid_study())
    out = tmp_path / "r"
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    capsys.readouterr()
    (out / "cases.csv").unlink()
    if damage == "folder":
        (out / "cases.csv").mkdir()
    elif damage == "fifo":
        os.mkfifo(out / "cases.csv")
    else:
        (out / "cases.csv").write_bytes(b"\xff\xfe\x00garbage\n")
    before = snapshot(out)
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1", "--resume"]) == 2
    one_line_error(capsys, "cases.csv", "--resume")
    assert snapshot(out) == before


@pytest.mark.parametrize("which", ["cwd", "cwd_parent", "home", "sticky"])
def test_overwrite_never_replaces_a_folder_that_holds_the_user_or_is_shared(tmp_path, capsys, monkeypatch,
                                                                            no_simulation, which):  # noqa: F811
    # qcar simulate --out /tmp --overwrite swapped a result in for /tmp and deleted every
    # file in it (other users' included); the working and home folders were as exposed
    from test_safety import snapshot

    top = tmp_path / "top"
    (top / "work" / "deep").mkdir(parents=True)
    (top / "notes.txt").write_text("mine")
    monkeypatch.chdir(top / "work" / "deep")
    monkeypatch.setenv("HOME", str(tmp_path / "elsewhere"))
    target = {"cwd": top / "work" / "deep", "cwd_parent": top}.get(which, top)
    if which == "home":
        monkeypatch.chdir(tmp_path)
        monkeypatch.setenv("HOME", str(top / "work"))
    if which == "sticky":
        monkeypatch.chdir(tmp_path)
        os.chmod(top, 0o1777)
    (target / "keep.txt").write_text("precious")
    before = snapshot(tmp_path)
    for cmd in (["simulate"], ["optimize", "--method", "shooting"]):
        assert main([*cmd, *QUICK, "--out", str(target), "--overwrite"]) == 2
        one_line_error(capsys, "--overwrite replaces a folder whole")
    assert snapshot(tmp_path) == before


def test_a_study_overwrite_of_a_folder_holding_the_working_folder_is_refused(tmp_path, capsys, monkeypatch):
    from conftest import grid_study

    f = tmp_path / "g.toml"
    f.write_text(grid_study())
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    assert main(["study", str(f), "--out", str(tmp_path), "--overwrite", "--quiet", "--jobs", "1"]) == 2
    one_line_error(capsys, "working folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml", "sub"]


@pytest.mark.parametrize("damage", ["deep_json", "plot_folder"])
def test_resume_refuses_a_damaged_record_or_output_name_before_any_case(tmp_path, capsys, damage):
    # a study.json of 100,000 nested arrays was "internal error: RecursionError"; a folder
    # named plot_k2.png was "internal error: Is a directory" after every case had run
    from conftest import grid_study
    from test_safety import snapshot

    f = tmp_path / "g.toml"
    f.write_text(grid_study())
    out = tmp_path / "r"
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    capsys.readouterr()
    if damage == "deep_json":
        (out / "study.json").write_text("[" * 100000 + "]" * 100000)
    else:
        plot = next(out.glob("plot_*.png"))
        plot.unlink()
        plot.mkdir()
    before = snapshot(out)
    assert main(["study", str(f), "--out", str(out), "--quiet", "--jobs", "1", "--resume"]) == 2
    one_line_error(capsys)
    assert snapshot(out) == before


def test_a_study_overwrite_of_the_folder_holding_its_own_file_is_refused(tmp_path, capsys):
    # qcar study other/g.toml --out other --overwrite replaced the folder whole and deleted
    # the study file itself (and study.json named a file that no longer existed)
    from conftest import grid_study
    from test_safety import snapshot

    f = tmp_path / "mine" / "g.toml"
    f.parent.mkdir()
    f.write_text(grid_study())
    (f.parent / "notes.txt").write_text("mine")
    before = snapshot(tmp_path)
    assert main(["study", str(f), "--out", str(f.parent), "--overwrite", "--quiet", "--jobs", "1"]) == 2
    one_line_error(capsys, "study file")
    assert snapshot(tmp_path) == before


def test_the_api_refuses_a_blank_scheduler_and_takes_numpy_jobs(tmp_path):
    # run_study(scheduler="") ran the study locally, where --scheduler '' is exit 2;
    # jobs=np.int64(1) was refused as not a whole number
    import numpy as np
    from conftest import grid_study

    import qcar

    f = tmp_path / "g.toml"
    f.write_text(grid_study())
    for blank in ("", "  "):
        with pytest.raises(qcar.UsageError, match="scheduler"):
            qcar.run_study(f, out=tmp_path / "o", scheduler=blank)
    assert not (tmp_path / "o").exists()
    for bad in (True, np.bool_(True), 1.0, "1", 0):
        with pytest.raises(qcar.UsageError, match="jobs"):
            qcar.run_study(f, out=tmp_path / "o", jobs=bad)
    assert qcar.run_study(f, out=tmp_path / "o", jobs=np.int64(1)).status == "complete"


def test_no_stray_matplotlib_warning_on_a_huge_road(tmp_path):
    # sine:a=1e300 printed matplotlib's "UserWarning: Tight layout not applied" and its
    # source line on stderr, beside qcar's own warning: lines
    import subprocess
    import sys

    cp = subprocess.run([sys.executable, "-m", "qcar", "simulate", *QUICK, "--road", "sine:a=1e300,wl=1",
                         "--out", str(tmp_path / "o")], capture_output=True, text=True,
                        env={**os.environ, "MPLBACKEND": "Agg"})
    assert cp.returncode == 0, cp.stderr
    assert "UserWarning" not in cp.stderr and "tight_layout" not in cp.stderr, cp.stderr
    assert all(line.startswith("qcar simulate: warning:") for line in cp.stderr.splitlines()), cp.stderr


def test_the_console_table_of_a_failed_load_case_run_has_no_internal_error():
    # a failed load-case optimization (last_iterate.objective null) was
    # "internal error: TypeError: unsupported operand type(s) for /" instead of its status
    from qcar.optimizer.writers import improvement_table

    doc = {"status": "failed",
           "objective": {"name": "wrms", "unit": "m/s^2", "nominal": 0.5, "optimal": None},
           "nominal_parameters": {"b2": 1500.0},
           "last_iterate": {"objective": None, "parameters": {"b2": 1400.0},
                            "constraints": {"susp_defl": 0.03}},
           "constraints": [{"name": "susp_defl", "limit": 0.03, "nominal": 0.03, "optimal": None, "unit": "m",
                            "active": False, "ok": True}]}
    text = improvement_table(doc)
    assert "n/a" in text.splitlines()[1] and "1400" in text


@pytest.mark.parametrize("how", ["design", "config", "start", "csv road"])
def test_overwrite_never_deletes_an_input_of_the_run(tmp_path, capsys, how):
    """``qcar simulate --design res/design.toml --out res --overwrite`` replaced ``res`` whole and
    deleted the design file it had just read; the same for --config, --start and csv: roads."""
    res = tmp_path / "res"
    res.mkdir()
    (res / "old.txt").write_text("an earlier result\n")
    if how == "design":
        (res / "design.toml").write_text('model = "seat3"\n[parameters]\nb2 = 1500.0\n')
        args = ["simulate", *QUICK, "--design", str(res / "design.toml")]
    elif how == "config":
        (res / "c.toml").write_text("[scenario]\nduration_s = 1.0\n")
        args = ["optimize", "--method", "shooting", *QUICK, "--config", str(res / "c.toml")]
    elif how == "start":
        (res / "design.toml").write_text('model = "seat3"\n[parameters]\nb1 = 700.0\nb2 = 1500.0\n'
                                         'k1 = 8000.0\nk2 = 23000.0\n')
        args = ["optimize", "--method", "shooting", *QUICK, "--start", str(res / "design.toml")]
    else:
        (res / "road.csv").write_text("x,z\n0,0\n10,0.001\n20,0\n30,0.001\n40,0\n")
        args = ["simulate", "--road", f"csv:{res / 'road.csv'}", "--duration", "1", "--lead-in", "0"]
    before = {p.name: p.read_bytes() for p in res.iterdir()}
    assert main([*args, "--out", str(res), "--overwrite"]) == 2
    one_line_error(capsys, "input of this run")
    assert {p.name: p.read_bytes() for p in res.iterdir()} == before
