"""qcar study: the paper's study, case counts, resume, Dask, determinism, config errors."""
import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import grid_study, qcar
from qcar.models.metrics import flatten

ROOT = Path(__file__).resolve().parents[3]
STUDIES = ROOT / "studies"


def rows_of(path):
    return list(csv.DictReader(io.StringIO(Path(path).read_text())))


def write(tmp_path, text, name="s.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


#: The small grid study with two more variations (12 cases).
GRID_EXTRA = """[[vary]]
name = "speed_kmh"
values = [30, 50]
[[vary]]
name = "k1"
values = [6000, 8550]
"""


def grid(batch: int) -> str:
    """The grid study's text with ``batch`` designs per task."""
    return grid_study(GRID_EXTRA, batch)


def test_paper_study_nominal_row_equals_qcar_simulate(tmp_path):
    out = tmp_path / "paper"
    r = qcar("study", str(STUDIES / "paper_variation.toml"), "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    rows = rows_of(out / "cases.csv")
    assert len(rows) == 7  # the base case, then the two off-nominal values of ms, b2, k2
    assert [r["varied"] for r in rows] == ["nominal", "ms", "ms", "b2", "b2", "k2", "k2"]
    sim = tmp_path / "sim"
    r2 = qcar("simulate", "--out", str(sim))  # the paper's scenario is simulate's default
    assert r2.returncode == 0, r2.stderr
    doc = json.loads((sim / "metrics.json").read_text())
    flat = {k: v for k, v in flatten(doc).items() if k != "seat_note"}
    nominal = rows[0]
    compared = 0
    for k, v in flat.items():
        if k not in nominal:
            continue
        compared += 1
        if isinstance(v, str):
            assert nominal[k] == v, k
        elif v is None:
            assert nominal[k] == "", k
        else:
            assert math.isclose(float(nominal[k]), v, rel_tol=1e-9, abs_tol=1e-15), (k, nominal[k], v)
    for key in ("seat_acc_max", "seat_acc_rms", "seat_disp_max", "seat_wrms", "suspension_defl_max",
                "tire_load_ratio_max", "stationary_seat_wrms"):
        assert key in nominal
    assert compared >= 25
    # the paper's values beside ours, and the notes on its inconsistencies
    for name in ("ms", "b2", "k2"):
        t = rows_of(out / f"table_{name}.csv")
        assert [r["row"] for r in t] == ["Min", "Nominal", "Max"]
        assert "paper_seat_acc_max" in t[0] and "rel_diff_seat_acc_max" in t[0]
        ours, paper = float(t[1]["seat_acc_max"]), float(t[1]["paper_seat_acc_max"])
        assert math.isclose(float(t[1]["rel_diff_seat_acc_max"]), ours / paper - 1, rel_tol=1e-6)
        assert float(t[1]["seat_acc_max"]) == pytest.approx(float(nominal["seat_acc_max"]), rel=1e-9)
    assert rows_of(out / "table_ms.csv")[1]["paper_seat_acc_max"] == "0.7122"
    assert rows_of(out / "table_b2.csv")[1]["paper_seat_acc_max"] == "0.9842"
    study = json.loads((out / "study.json").read_text())
    notes = " ".join(study["notes"])
    assert "identical" in notes and "0.7122" in notes and "0.9842" in notes
    assert "not self-consistent" in r.stdout
    # every default filled in: the paper's scenario plus the documented sampling defaults
    assert study["study"]["scenario"] == {"road": "iso8608:C", "speed_kmh": 40.0, "duration_s": 4.0,
                                          "seed": 1, "dt": 0.001, "lead_in_s": 5.0}
    assert "numpy" in study["versions"]
    for name in ("ms", "b2", "k2"):
        assert (out / f"plot_{name}.png").stat().st_size > 1000


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    """The 12-case grid study (5 designs a task, the last task short) run once in two
    processes: ``(study file, result folder)``; two tests read it."""
    d = tmp_path_factory.mktemp("grid")
    f, out = write(d, grid(5)), d / "full"
    r = qcar("study", str(f), "--out", str(out), "--quiet", "--jobs", "2")
    assert r.returncode == 0, r.stderr
    return f, out


def test_grid_and_variation_case_counts(tmp_path, grid_run):
    rows = rows_of(grid_run[1] / "cases.csv")
    assert len(rows) == 3 * 2 * 2
    assert [int(r["case_id"]) for r in rows] == list(range(12))
    combos = {(r["b2"], r["speed_kmh"], r["k1"]) for r in rows}
    assert len(combos) == 12
    assert all(r["error"] == "" and float(r["seat_wrms"]) > 0 for r in rows)
    var = write(tmp_path, """kind = "variation"
[scenario]
duration_s = 1.0
[[vary]]
name = "ms"
values = [300, 325, 350, 350]
[[vary]]
name = "speed_kmh"
values = [20, 60]
""", "v.toml")
    out2 = tmp_path / "v"
    r = qcar("study", str(var), "--out", str(out2), "--quiet")
    assert r.returncode == 0, r.stderr
    rows = rows_of(out2 / "cases.csv")
    # base + ms 300, 350 (325 is the base, 350 repeated) + speed 20, 60 (40 is not listed)
    assert len(rows) == 5
    assert [r["varied"] for r in rows] == ["nominal", "ms", "ms", "speed_kmh", "speed_kmh"]
    t = rows_of(out2 / "table_speed_kmh.csv")
    assert [r["row"] for r in t] == ["Min", "Nominal", "Max"]
    assert [float(r["speed_kmh"]) for r in t] == [20, 40, 60]


def test_resume_after_interruption_gives_the_same_bytes(tmp_path, grid_run):
    f, full = grid_run
    expect = (full / "cases.csv").read_bytes()
    # An interrupted run: some finished rows in completion order, then a torn line.
    part = tmp_path / "part"
    part.mkdir()
    (part / "study.json").write_bytes((full / "study.json").read_bytes())  # the folder is this study's
    lines = expect.decode().splitlines(keepends=True)
    kept = [lines[0]] + [lines[i] for i in (4, 1, 2, 9, 3)]
    (part / "cases.csv").write_text("".join(kept) + lines[6][:25])
    r = qcar("study", str(f), "--out", str(part), "--quiet", "--resume", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    assert "5 resumed" in r.stdout
    assert (part / "cases.csv").read_bytes() == expect
    # resuming a finished study runs nothing and changes nothing
    r = qcar("study", str(f), "--out", str(part), "--quiet", "--resume")
    assert r.returncode == 0 and "12 resumed" in r.stdout
    assert (part / "cases.csv").read_bytes() == expect
    # --resume refuses another study's folder
    other = write(tmp_path, grid(3), "other.toml")
    r = qcar("study", str(other), "--out", str(part), "--quiet", "--resume")
    assert r.returncode == 2 and "another study" in r.stderr


def test_killed_run_keeps_finished_rows_and_resume_completes(tmp_path):
    f = write(tmp_path, grid(1).replace("duration_s = 1.0", "duration_s = 3.0"))
    full = tmp_path / "full"
    assert qcar("study", str(f), "--out", str(full), "--quiet").returncode == 0
    expect = (full / "cases.csv").read_bytes()
    out = tmp_path / "killed"
    p = subprocess.Popen([sys.executable, "-m", "qcar", "study", str(f), "--out", str(out),
                          "--quiet", "--jobs", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import time

    t0 = time.time()
    while time.time() - t0 < 60 and p.poll() is None:
        csvf = out / "cases.csv"
        if csvf.exists() and csvf.read_text().count("\n") >= 4:
            break
        time.sleep(0.005)
    p.kill()
    p.wait()
    text = (out / "cases.csv").read_text()
    finished = [ln for ln in text.splitlines(keepends=True)[1:] if ln.endswith("\n")]
    assert len(finished) >= 3
    full_lines = set(expect.decode().splitlines(keepends=True))
    assert all(ln in full_lines for ln in finished)  # every finished row intact
    r = qcar("study", str(f), "--out", str(out), "--quiet", "--resume")
    assert r.returncode == 0, r.stderr
    assert (out / "cases.csv").read_bytes() == expect


def test_failed_case_is_a_row_and_the_study_goes_on(tmp_path, monkeypatch):
    from qcar.optimizer.study import load_study, run_study, runner

    real = runner._metrics_rows

    def flaky(model, params, scenario):
        if any(p["b2"] == 2100.0 and p["k1"] == 6000.0 for p in params):
            raise RuntimeError("injected failure")
        return real(model, params, scenario)

    monkeypatch.setattr(runner, "_metrics_rows", flaky)
    study = load_study(write(tmp_path, grid(4)))
    run_study(study, out=tmp_path / "o", jobs=1, quiet=True)
    rows = rows_of(tmp_path / "o" / "cases.csv")
    assert len(rows) == 12
    bad = [r for r in rows if r["error"]]
    assert len(bad) == 2 and all("injected failure" in r["error"] for r in bad)
    assert all(r["b2"] == "2100" and r["k1"] == "6000" and r["seat_wrms"] == "" for r in bad)
    assert all(float(r["seat_wrms"]) > 0 for r in rows if not r["error"])


def test_dask_local_cluster_gives_the_same_csv(tmp_path):
    distributed = pytest.importorskip("distributed")
    from qcar.optimizer.study import load_study, run_study

    text = """kind = "sample"
n = 30
method = "lhs"
seed = 3
batch = 7
[scenario]
duration_s = 1.0
[ranges]
b2 = [800.0, 3000.0]
k2 = [15000.0, 40000.0]
seed = [1, 4]
"""
    f = write(tmp_path, text)
    run_study(load_study(f), out=tmp_path / "local", jobs=2, quiet=True)
    with distributed.LocalCluster(n_workers=1, processes=False, host="127.0.0.1", protocol="tcp://",
                                  dashboard_address="127.0.0.1:0") as cluster:
        run_study(load_study(f), out=tmp_path / "dask", scheduler=cluster.scheduler_address, quiet=True)
    local = (tmp_path / "local" / "cases.csv").read_bytes()
    assert local == (tmp_path / "dask" / "cases.csv").read_bytes()
    rows = rows_of(tmp_path / "local" / "cases.csv")
    assert len(rows) == 30 and {r["seed"] for r in rows} <= {"1", "2", "3", "4"}
    # LHS: one design in each of the 30 strata of every sampled range
    b2 = sorted(float(r["b2"]) for r in rows)
    assert all(800 + i * 2200 / 30 <= x <= 800 + (i + 1) * 2200 / 30 for i, x in enumerate(b2))


def test_same_file_same_bytes(tmp_path):
    f = write(tmp_path, """kind = "sample"
n = 12
method = "random"
seed = 5
batch = 5
[scenario]
duration_s = 1.0
[ranges]
ms = [280.0, 370.0]
""")
    for d in ("a", "b"):
        assert qcar("study", str(f), "--out", str(tmp_path / d), "--quiet").returncode == 0
    assert (tmp_path / "a" / "cases.csv").read_bytes() == (tmp_path / "b" / "cases.csv").read_bytes()


BAD = [
    ('kind = "grid"\n[[vary]]\nnmae = "b2"\nvalues = [1]\n', ["nmae", "did you mean 'name'"]),
    ('kind = "grid"\nspeeed = 3\n[[vary]]\nname = "b2"\nvalues = [1]\n', ["speeed"]),
    ('kind = "grid"\n[scenario]\nsped_kmh = 40\n[[vary]]\nname = "b2"\nvalues = [1]\n',
     ["sped_kmh", "did you mean 'speed_kmh'"]),
    ('kind = "grid"\n[[vary]]\nname = "b2"\nvalues = []\n', ["empty"]),
    ('kind = "sample"\nn = 10\n', ["ranges"]),
    ('kind = "gird"\n[[vary]]\nname = "b2"\nvalues = [1]\n', ["gird", "did you mean 'grid'"]),
    ('kind = "pareto"\n', ["pareto", "needs a [pareto] table"]),
    ('kind = "grid"\n[[vary]]\nname = "b2"\nvalues = ["soft"]\n', ["must be a number"]),
    ('kind = "grid"\n[scenario]\nseed = 1.5\n[[vary]]\nname = "b2"\nvalues = [1]\n', ["whole number"]),
    ('kind = "grid"\n[[vary]]\nname = "bb2"\nvalues = [1]\n', ["bb2", "did you mean 'b2'"]),
    ('kind = "grid"\n[[vary]]\nname = "ms"\nvalues = [300, -5]\n', ["ms", ">"]),
    ('kind = "grid"\n[[vary]]\nname = "road"\nvalues = ["iso8608:Q"]\n', ["iso8608:Q"]),
    ('kind = "grid"\n[[vary]]\nname = "speed_kmh"\nvalues = [40, 0]\n', ["speed_kmh"]),
    ('kind = "sample"\nn = 5\n[ranges]\nk2 = [3e4, 2e4]\n', ["lo must be below hi"]),
    ('kind = "grid"\nmodel = "seat4"\n[[vary]]\nname = "b2"\nvalues = [1]\n', ["seat4", "seat3"]),
    ('kind = "grid"\n[parameters]\nmx = 3\n[[vary]]\nname = "b2"\nvalues = [1]\n', ["mx"]),
    ('kind = "grid\n', ["invalid TOML"]),
]


@pytest.mark.parametrize("text,needles", BAD)
def test_bad_study_file_is_one_line_exit_2_and_nothing_written(tmp_path, text, needles):
    f = write(tmp_path, text, "bad_study.toml")
    out = tmp_path / "out"
    r = qcar("study", str(f), "--out", str(out))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert "bad_study.toml" in lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad_study.toml"]


def test_optimize_study_rows(tmp_path):
    f = write(tmp_path, """kind = "optimize"
[scenario]
duration_s = 1.0
lead_in_s = 0.5
[[vary]]
name = "road"
values = ["iso8608:B", "iso8608:D"]
[optimize]
objective = "wrms"
design = ["b2", "k2"]
""")
    out = tmp_path / "o"
    r = qcar("study", str(f), "--out", str(out), "--quiet", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    rows = rows_of(out / "cases.csv")
    assert [r["road"] for r in rows] == ["iso8608:B", "iso8608:D"]
    for row in rows:
        assert row["error"] == "", row["error"]
        assert row["status"] in ("optimal", "infeasible", "failed")
        assert float(row["opt_b2"]) > 0 and float(row["opt_k2"]) > 0
        if row["status"] == "optimal":
            assert float(row["objective_optimal"]) <= float(row["objective_nominal"]) * (1 + 1e-6)


#: Two stationary optimizations under absolute limits: class A meets them, class E cannot.
INFEASIBLE_STUDY = """name = "one-infeasible"
kind = "optimize"
[scenario]
duration_s = 1.0
lead_in_s = 0.5
[[vary]]
name = "road"
values = ["iso8608:A", "iso8608:E"]
[optimize]
objective = "wrms"
design = ["b1", "b2", "k1", "k2"]
statistic = "stationary"
[optimize.limits]
susp_defl = 0.04
seat_defl = 0.03
tire_load = 0.8
"""


@pytest.fixture(scope="module")
def infeasible_study(tmp_path_factory):
    """The study above, run without --quiet into a pipe (stderr is not a terminal)."""
    tmp = tmp_path_factory.mktemp("inf")
    f = tmp / "s.toml"
    f.write_text(INFEASIBLE_STUDY)
    r = qcar("study", str(f), "--out", str(tmp / "o"), "--jobs", "1")
    return r, tmp / "o"


def test_an_infeasible_case_is_counted_and_named_wherever_a_user_looks(infeasible_study):
    r, out = infeasible_study
    rows = rows_of(out / "cases.csv")
    assert [row["status"] for row in rows] == ["optimal", "infeasible"]  # the premise
    doc = json.loads((out / "study.json").read_text())
    assert doc["counts"]["infeasible"] == 1 and doc["counts"]["failed"] == 0  # failed: rows with an error
    assert doc["summary_left_out"] == [{"case_id": 1, "case": "case 1 (road iso8608:E)",
                                        "reason": "infeasible"}]
    assert all(s["cases"] == 1 for s in doc["summary"].values())
    assert doc["summary"]["objective_optimal"]["unit"] == "m/s^2"
    assert "2/2 cases, 1 infeasible" in r.stdout
    assert "summary over 1 of 2 cases; left out: case 1 (road iso8608:E): infeasible" in r.stdout
    assert "warning: 1 of 2 cases left out of the summary" in r.stderr
    md = (out / "report.md").read_text()
    assert "1 infeasible" in md and "left out: case 1 (road iso8608:E): infeasible" in md
    assert "| infeasible | 1 |" in md


def test_no_progress_bar_into_a_pipe(infeasible_study, tmp_path):
    """tqdm draws only on a terminal: a log gets no carriage-return lines (study and pareto)."""
    r, _ = infeasible_study
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr and "case/s" not in r.stderr and "it/s" not in r.stderr
    p = qcar("pareto", "--tradeoff", "seat_defl", "--points", "2", "--statistic", "stationary",
             "--out", str(tmp_path / "p"))
    assert p.returncode in (0, 1), p.stderr
    assert "\r" not in p.stderr and "solve/s" not in p.stderr and "solve]" not in p.stderr


def test_progress_bar_on_a_terminal(tmp_path, monkeypatch):
    """The same run on a terminal does draw the bar (the check above can fail)."""
    from qcar.optimizer.study import load_study, run_study

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    f = write(tmp_path, grid(4))
    lines = []
    monkeypatch.setattr(sys.stderr, "write", lambda s: lines.append(s) or len(s), raising=False)
    run_study(load_study(f), out=tmp_path / "o", jobs=1)
    assert any("\r" in s for s in lines)


def test_load_case_study_report_has_a_row_per_case_with_the_worst_marked(tmp_path):
    f = write(tmp_path, """name = "lc"
kind = "optimize"
[optimize]
statistic = "stationary"
aggregate = "max"
[optimize.limits]
susp_defl = 0.04
seat_defl = 0.03
tire_load = 0.65
[[optimize.scenarios]]
speed_kmh = 30
parameters = { mp = 55 }
[[optimize.scenarios]]
speed_kmh = 80
parameters = { mp = 110 }
""")
    out = tmp_path / "o"
    r = qcar("study", str(f), "--out", str(out), "--quiet", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    (row,) = rows_of(out / "cases.csv")
    assert row["status"] == "optimal"
    md = (out / "report.md").read_text()
    part = md.split("## Load cases", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in part.splitlines() if ln.startswith("| mp=")]
    assert [ln.split("|")[1].strip() for ln in lines] == ["mp=55, 30 km/h", "mp=110, 80 km/h"]
    for i, ln in enumerate(lines, 1):
        cells = [c.strip() for c in ln.strip("|").split("|")]
        assert cells[3] == f"{float(row[f'scenario_{i}_objective_optimal']):.4g}"
        assert cells[5] == (row[f"scenario_{i}_active"].replace(" ", ", ") or "none")
        assert (cells[6] == "worst") == (cells[0] == row["worst_case"])
    assert sum(ln.rstrip(" |").endswith("worst") for ln in lines) == 1
    assert "susp_defl <= 0.04 m" in part
