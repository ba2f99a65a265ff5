"""Every command against a baseline commit, in one run: whole processes, medians of 3.

Run: ``python benchmarks/bench_speed.py [--runs 3] [--baseline 353d145] [--baseline-dir DIR]
[--no-study] [--pareto-runs 0] [--user-runs 0]``

Self-contained: the baseline commit (default ``353d145``, the code before the
"every command in about a second" work) is checked out with ``git worktree add
--detach`` into ``DIR`` (default ``$TMPDIR/qcar-bench-baseline-<commit>``, kept for
the next run) and installed there in a virtual environment of its own
(``python -m venv --system-site-packages``, ``pip install -e DIR --no-deps``);
``--baseline none`` times this checkout alone. This checkout is run by the
interpreter that runs the script (its environment must hold this qcar, e.g. the
worktree's ``.venv/bin/python``).

Every row is a whole ``python -m qcar`` process, timed by wall clock and by CPU
time (user + system of the process and its children). The rows are interleaved
run by run and the baseline and this checkout alternate within each row, so a
change in the machine's load hits both alike; each figure is the median of its
runs, and the load average is printed with every run and in the table's header; the
last column is the median of each run's own ratio (baseline and checkout back to back).
On a loaded machine read the ratios, not the seconds.

Rows: ``qcar --help``; ``qcar simulate`` (the default scenario: simulation,
metrics, CSV, 7 PNGs); ``qcar optimize --statistic stationary``; ``qcar optimize
--method shooting`` and ``qcar optimize`` (collocation; the re-simulated
objective is printed); ``qcar study`` of 10,000 LHS designs (the study of
``bench_study.py``; ``--no-study`` skips it). ``--pareto-runs N`` adds the default
front, ``--user-runs N`` the user's SLSQP-over-lsim script (this checkout only).
Three rows of this checkout alone time ``qcar simulate`` and the stationary optimize
with two figure workers and with none (``QCAR_FIGURE_WORKER``), the measure of the
default of one.
Ends with the markdown table for benchmarks/README.md. Takes about 3 minutes on a
quiet 2-core machine with the default 3 runs (plus about 30 s to install the
baseline the first time).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from common import machine_line, objective_of, run_user_script, timed_cpu

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
#: The commit before this work: the default baseline.
BASELINE = "353d145"
#: Goals (wall seconds, quiet 2-core machine, medians of 3).
GOALS = {"qcar --help": 0.3, "qcar simulate": 0.8, "qcar optimize --statistic stationary": 1.0,
         "qcar optimize --method shooting": 1.5, "qcar optimize": 3.0, "qcar study (10,000 designs)": 3.0}
STUDY_N = 10_000
#: Rows of this checkout alone: the figure workers' count (the default is one).
VARIANTS = {"qcar simulate [QCAR_FIGURE_WORKER=2]": ("qcar simulate", "2"),
            "qcar simulate [QCAR_FIGURE_WORKER=off]": ("qcar simulate", "off"),
            "qcar optimize --statistic stationary [QCAR_FIGURE_WORKER=2]":
                ("qcar optimize --statistic stationary", "2")}


def study_text() -> str:
    """The 10,000-design LHS study of ``bench_study.py``."""
    sys.path.insert(0, str(HERE))
    from bench_study import STUDY

    return STUDY.format(n=STUDY_N)


def baseline_python(commit: str, folder: Path | None) -> tuple[str, Path, str]:
    """The interpreter of the baseline checkout (made on first use), its folder and full hash."""
    full = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--verify", f"{commit}^{{commit}}"],
                          capture_output=True, text=True)
    if full.returncode != 0:
        raise SystemExit(f"bench_speed: baseline {commit!r} is no commit of {REPO}: {full.stderr.strip()}")
    full_hash = full.stdout.strip()
    folder = folder or Path(tempfile.gettempdir()) / f"qcar-bench-baseline-{full_hash[:12]}"
    py = folder / ".venv" / "bin" / "python"
    if not (folder / ".git").exists():
        print(f"setting up the baseline {full_hash[:12]} in {folder} (git worktree add, venv, pip -e)",
              flush=True)
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(folder), full_hash],
                       check=True, capture_output=True)
    head = subprocess.run(["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    if head != full_hash:
        raise SystemExit(f"bench_speed: {folder} holds {head[:12]}, not the baseline {full_hash[:12]}")
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(folder / ".venv")],
                       check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "-e", str(folder), "--no-deps"], check=True)
    where = subprocess.run([str(py), "-c", "import qcar; print(qcar.__file__)"], capture_output=True,
                           text=True).stdout.strip()
    if not where.startswith(str(folder)):
        raise SystemExit(f"bench_speed: the baseline interpreter imports qcar from {where}, not {folder}")
    return str(py), folder, full_hash


def command_lines(python: str, work: Path, tag: str, i: int, study: bool,
                  pareto: bool) -> dict[str, list[str]]:
    """The command lines of run ``i`` by label (each writes into its own folder)."""
    q = [python, "-m", "qcar"]
    o = lambda name: str(work / f"{name}-{tag}-{i}")  # noqa: E731
    out = {"qcar --help": q + ["--help"],
           "qcar simulate": q + ["simulate", "--out", o("sim")],
           "qcar optimize --statistic stationary": q + ["optimize", "--statistic", "stationary", "--quiet",
                                                        "--out", o("st")],
           "qcar optimize --method shooting": q + ["optimize", "--method", "shooting", "--quiet",
                                                   "--out", o("sh")],
           "qcar optimize": q + ["optimize", "--quiet", "--out", o("co")]}
    if tag == "now":
        for label, (row, _) in VARIANTS.items():
            out[label] = out[row][:-1] + [out[row][-1] + "-" + label.split("=")[-1].rstrip("]")]
    if study:
        out["qcar study (10,000 designs)"] = q + ["study", str(work / "bench-study.toml"), "--quiet",
                                                   "--out", o("study")]
    if pareto:
        out["qcar pareto --tradeoff susp_defl"] = q + ["pareto", "--tradeoff", "susp_defl", "--quiet",
                                                       "--out", o("pa")]
    return out


def result_of(cmd: list[str]) -> str:
    """What the run found: the re-simulated objective, the front's points, the study's rows."""
    out = Path(cmd[-1])
    if (out / "optimum.json").is_file():
        doc = json.loads((out / "optimum.json").read_text())
        return f"{doc['status']}, {doc['objective']['name']} {objective_of(doc):.5f}"
    if (out / "pareto.json").is_file():
        doc = json.loads((out / "pareto.json").read_text())
        return f"{doc['status']}, {doc['counts']['optimal']} of {doc['points']} points verified"
    if (out / "cases.csv").is_file():
        return f"{(out / 'cases.csv').read_text().count(chr(10)) - 1} designs"
    return ""


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of each command (median; default 3)")
    ap.add_argument("--baseline", default=BASELINE,
                    help=f"baseline commit (default {BASELINE}); 'none' times this checkout alone")
    ap.add_argument("--baseline-dir", type=Path, default=None,
                    help="where the baseline is checked out (default $TMPDIR/qcar-bench-baseline-<hash>)")
    ap.add_argument("--no-study", action="store_true", help="skip the 10,000-design study row")
    ap.add_argument("--pareto-runs", type=int, default=0, help="runs of the default front (default 0)")
    ap.add_argument("--user-runs", type=int, default=0,
                    help="runs of the user's SLSQP-over-lsim script (default 0)")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.pareto_runs < 0 or args.user_runs < 0:
        ap.error("--runs must be >= 1, --pareto-runs and --user-runs >= 0")
    pythons = [("now", sys.executable)]
    base_label = None
    if args.baseline != "none":
        py, folder, full = baseline_python(args.baseline, args.baseline_dir)
        pythons.insert(0, ("base", py))
        base_label = full[:7]
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    started = datetime.datetime.now(datetime.timezone.utc)
    load_start = load()
    walls: dict[tuple[str, str], list[float]] = {}
    cpus: dict[tuple[str, str], list[float]] = {}
    found: dict[tuple[str, str], str] = {}
    loads: list[float] = []
    env = {**os.environ, "MPLBACKEND": "Agg"}
    with tempfile.TemporaryDirectory(prefix="bench-speed-") as tmp:
        work = Path(tmp)
        if not args.no_study:
            (work / "bench-study.toml").write_text(study_text())
        for i in range(args.runs):
            labels = command_lines("python", work, "now", i, not args.no_study, i < args.pareto_runs)
            for label in labels:
                for tag, python in pythons:
                    if label in VARIANTS and tag != "now":
                        continue
                    cmd = command_lines(python, work, tag, i, not args.no_study, i < args.pareto_runs)[label]
                    extra = {"QCAR_FIGURE_WORKER": VARIANTS[label][1]} if label in VARIANTS else {}
                    wall, cpu, r = timed_cpu(cmd, env={**env, **extra})
                    # exit 1 is an honest "not optimal" (an optimize or a partial front): timed
                    if r.returncode not in (0, 1) or (r.returncode == 1 and not result_of(cmd)):
                        raise SystemExit(f"{label} ({tag}) failed (exit {r.returncode}): "
                                         f"{r.stderr.strip()[-500:]}")
                    walls.setdefault((label, tag), []).append(wall)
                    cpus.setdefault((label, tag), []).append(cpu)
                    found[(label, tag)] = result_of(cmd)
                    loads.append(os.getloadavg()[0])
                    print(f"  run {i + 1}/{args.runs} {tag:>4s} {label:<38s} {wall:7.2f} s "
                          f"(CPU {cpu:6.2f} s) load {load()}  {found[(label, tag)]}", flush=True)
    user = []
    for i in range(args.user_runs):
        user.append(run_user_script())
        print(f"  user run {i + 1}/{args.user_runs} {user[-1]['wall']:7.2f} s (CPU {user[-1]['cpu']:.2f} s), "
              f"a_w on qcar's re-simulation {user[-1]['qcar_wrms']:.5f}", flush=True)
    med = {k: statistics.median(v) for k, v in walls.items()}
    cpu = {k: statistics.median(v) for k, v in cpus.items()}
    ended = datetime.datetime.now(datetime.timezone.utc)
    print()
    print(machine_line())
    print(f"date {started:%Y-%m-%d %H:%M}-{ended:%H:%M} UTC; this checkout {head}"
          + (f", baseline {base_label}" if base_label else "") + f"; {args.runs} runs each, medians; "
          f"load average (1/5/15 min) at start {load_start}, at end {load()}, 1-min during the runs "
          f"{min(loads):.1f}-{max(loads):.1f}; run time {(ended - started).total_seconds() / 60:.1f} min")
    print()
    cols = ["command", "goal (s)"]
    if base_label:
        cols += [f"{base_label} wall (s)"]
    cols += ["wall (s)"]
    if base_label:
        cols += ["speed-up (wall)", f"{base_label} CPU (s)"]
    cols += ["CPU (s)"]
    if base_label:
        cols += ["speed-up (CPU)", "per-run speed-up (wall)"]
    cols += ["result"]
    print("| " + " | ".join(cols) + " |")
    print("|---" * len(cols) + "|")
    for label in dict.fromkeys(k[0] for k in walls):
        now = (label, "now")
        goal = GOALS.get(label)
        row = [f"`{label}`", "" if goal is None else f"{goal:g}"]
        base = (label, "base")
        has = base_label and base in med
        if base_label:
            row += [f"{med[base]:.2f}" if has else ""]
        row += [f"{med[now]:.2f}"]
        if base_label:
            row += [f"{med[base] / med[now]:.2f}x" if has else "", f"{cpu[base]:.2f}" if has else ""]
        row += [f"{cpu[now]:.2f}"]
        if base_label:
            # each run's pair ran back to back: their ratio carries the least of the load's drift
            pairs = [b / n for b, n in zip(walls.get(base, []), walls[now])]
            row += [f"{cpu[base] / cpu[now]:.2f}x" if has else "",
                    f"{statistics.median(pairs):.2f}x" if has else ""]
        same = "" if not has or found[base] == found[now] else f" (baseline: {found[base]})"
        row += [found[now] + same]
        print("| " + " | ".join(row) + " |")
    if user:
        uw = statistics.median(u["wall"] for u in user)
        print(f"\nuser's SLSQP over scipy.signal.lsim: {uw:.1f} s wall, a_w {user[-1]['qcar_wrms']:.5f} "
              "(qcar's re-simulation)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
