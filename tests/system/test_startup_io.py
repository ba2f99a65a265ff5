"""Start-up and fixed-work infrastructure (issue 9): lazy imports, versions from
package metadata, numpy CSV writing, the pyplot-free plot layer and the numpy
chirp z-transform of the road generator.

References are independent: pandas' own CSV writer (the bytes the files had),
the libraries' own ``__version__``, a brute-force per-column min/max, and
``scipy.signal.czt`` plus the direct harmonic sum.
"""
import hashlib
import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from qcar.models import SEAT3, Scenario, simulate
from qcar.models.road import chirp_z, parse
from qcar.optimizer import plots
from qcar.optimizer.commands.simulate import COLUMNS, timeseries_columns
from qcar.optimizer.output import csv_text, versions


def _loaded_after(code: str) -> set[str]:
    """Modules loaded by a fresh interpreter after running ``code``."""
    prog = code + "\nimport sys, json; print(json.dumps(sorted(sys.modules)))"
    r = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, check=True)
    return set(json.loads(r.stdout.strip().splitlines()[-1]))


def test_parser_needs_no_numerical_libraries_beyond_numpy():
    # numpy comes with the model registry (--model's choices); nothing heavier may
    mods = _loaded_after("from qcar.optimizer.cli import build_parser; build_parser()")
    heavy = {"scipy", "pandas", "matplotlib", "casadi"}
    assert not heavy & {m.split(".")[0] for m in mods}


def test_simulate_loads_neither_pyplot_pandas_casadi_nor_scipy_signal(tmp_path):
    out = tmp_path / "s"
    mods = _loaded_after("from qcar.optimizer.cli import main\n"
                         f"assert main(['simulate', '--out', {str(out)!r}]) == 0")
    assert (out / "road_psd.png").is_file()
    # scipy.signal (0.8-1 s) and scipy.stats come with it; the PSD plots use models.spectral
    for name in ("matplotlib.pyplot", "pandas", "casadi", "scipy.signal", "scipy.stats"):
        assert name not in mods, name


@pytest.mark.parametrize("size, nperseg", [(4001, 1024), (9001, 2048), (1001, 255), (17, 16), (10, 16)])
def test_welch_equals_scipy_signal_welch(size, nperseg):
    import warnings

    from qcar.models.spectral import welch
    from scipy.signal import welch as scipy_welch

    y = np.random.default_rng(size).standard_normal(size) * 3.0 + 1.5  # a mean to detrend
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns when nperseg > size (and clips it, as welch does)
        f_ref, p_ref = scipy_welch(y, fs=1000.0, nperseg=nperseg)
    f, p = welch(y, 1000.0, nperseg)
    np.testing.assert_array_equal(f, f_ref)
    assert np.max(np.abs(p - p_ref)) <= 1e-12 * np.max(p_ref)


def test_road_profile_of_a_random_road_is_the_harmonic_sum(tmp_path, monkeypatch):
    from qcar.optimizer import figures

    drawn = {}
    monkeypatch.setattr(plots, "line", lambda ax, x, y, *a, **k: drawn.update(x=x, y=y))
    monkeypatch.setattr(plots, "save", lambda fig, path: plots.release(fig))
    sc = Scenario(duration_s=2.0)
    figures.road_profile(tmp_path / "r.png", sc)
    x = sc.speed * sc.dt * np.arange(sc.steps + 1)
    np.testing.assert_allclose(drawn["x"], x, rtol=1e-15, atol=1e-12)
    direct = sc.make_road().height(x) * 1e3  # mm, the direct sum over every harmonic
    assert np.max(np.abs(drawn["y"] - direct)) < 1e-9  # mm


def test_help_exits_zero_without_traceback():
    r = subprocess.run([sys.executable, "-m", "qcar", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "simulate" in r.stdout and not r.stderr


def test_versions_from_metadata_equal_the_imported_libraries():
    import casadi
    import matplotlib
    import scipy

    v = versions()
    for mod in (np, scipy, pd, casadi, matplotlib):
        assert v[mod.__name__] == mod.__version__
    assert set(v) == {"qcar", "python", "numpy", "scipy", "pandas", "casadi", "matplotlib"}


def test_timeseries_csv_bytes_equal_pandas():
    sim = simulate(SEAT3, None, Scenario(duration_s=1.0, seed=4))
    cols = timeseries_columns(sim)
    assert list(cols) == list(COLUMNS)
    ref = pd.DataFrame(cols, columns=list(COLUMNS)).to_csv(index=False, float_format="%.10g")
    assert csv_text(cols) == ref


def test_csv_edge_values_equal_pandas():
    x = np.array([0.0, -0.0, 1e-300, np.nan, np.inf, -np.inf, 1.23456789012345, 1e20, 5e-324, -7.5])
    cols = {"a": x, "b": np.arange(x.size, dtype=float)}
    assert csv_text(cols) == pd.DataFrame(cols).to_csv(index=False, float_format="%.10g")
    finite = {"a": x[np.isfinite(x)]}
    assert csv_text(finite) == pd.DataFrame(finite).to_csv(index=False, float_format="%.10g")


def _brute_decimate(y, ncols):
    run = -(-y.size // ncols)
    keep = {0, y.size - 1}
    for lo in range(0, y.size, run):
        seg = y[lo:lo + run]
        keep |= {lo + int(np.argmin(seg)), lo + int(np.argmax(seg))}
    return np.array(sorted(keep))


@pytest.mark.parametrize("n,ncols", [(4001, 770), (4001, 1999), (20001, 770), (1001, 3)])
def test_decimation_keeps_every_columns_min_and_max(n, ncols):
    rng = np.random.default_rng(n)
    x = np.linspace(0.0, 4.0, n)
    y = np.cumsum(rng.normal(size=n)) + 5 * np.sin(40 * x)
    xd, yd = plots.decimate(x, y, ncols)
    idx = _brute_decimate(y, ncols)
    assert np.array_equal(xd, x[idx]) and np.array_equal(yd, y[idx])
    assert yd.size <= 2 * ncols + 2 < n
    assert yd.max() == y.max() and yd.min() == y.min()


def test_decimation_leaves_short_or_nonfinite_lines_alone():
    x = np.arange(100.0)
    y = np.sin(x)
    assert plots.decimate(x, y, 50)[1] is y or np.array_equal(plots.decimate(x, y, 50)[1], y)
    y2 = y.copy()
    y2[5] = np.nan
    assert plots.decimate(np.arange(1000.0), np.resize(y2, 1000), 10)[1].size == 1000


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_plots_are_deterministic_on_fresh_and_reused_figures(tmp_path):
    t = np.linspace(0.0, 4.0, 4001)
    y = np.sin(2 * math.pi * 1.1 * t) + 0.2 * np.sin(2 * math.pi * 11 * t)
    series = [("a", y), ("b", 0.5 * y)]
    plots._POOL.clear()
    plots.time_series(tmp_path / "fresh.png", t, series, "y (m)", "title")
    # dirty the pooled figure with other margins, a layout and other artists
    fig, axes = plots.subplots(2, 1, figsize=(7, 3.4))
    fig.subplots_adjust(left=0.3)
    axes[0].plot([0, 1], [1, 0])
    plots.save(fig, tmp_path / "other.png")
    plots.time_series(tmp_path / "reused.png", t, series, "y (m)", "title")
    assert _digest(tmp_path / "fresh.png") == _digest(tmp_path / "reused.png")
    assert _digest(tmp_path / "fresh.png") != _digest(tmp_path / "other.png")
    plots._POOL.clear()
    plots.time_series(tmp_path / "again.png", t, series, "y (m)", "title")
    assert _digest(tmp_path / "fresh.png") == _digest(tmp_path / "again.png")


@pytest.mark.parametrize("n,count", [(1, 5), (7, 3), (2820, 9001), (300, 24001)])
def test_chirp_z_matches_scipy_and_the_direct_sum(n, count):
    from scipy.signal import czt

    rng = np.random.default_rng(n)
    c = rng.normal(size=n) + 1j * rng.normal(size=n)
    theta = 2 * math.pi * 0.001 * 0.0111
    ours = chirp_z(c, count, theta)
    ref = czt(c, count, w=np.exp(1j * theta), a=1.0)
    scale = np.abs(c).sum()
    assert np.max(np.abs(ours - ref)) < 1e-9 * scale
    k = np.arange(0, count, max(1, count // 40))
    direct = np.exp(1j * theta * np.outer(k, np.arange(n)).astype(float)) @ c
    assert np.max(np.abs(ours[k] - direct)) < 1e-12 * scale


def test_road_samples_equal_the_direct_harmonic_sum():
    r = parse("iso8608:C", seed=3)
    x0, dx, count = -55.5, 40 / 3.6 * 1e-3, 9001
    fast = r.sample(x0, dx, count)
    direct = r.height(x0 + dx * np.arange(count))
    assert np.max(np.abs(fast - direct)) < 1e-13  # m; scipy.signal.czt was 2.7e-12 off
