"""ISO 8608 random roads and deterministic inputs against their definitions.

Reference: ISO 8608 displacement PSD Gd(n) = Gd(n0) (n/n0)^-2, n0 = 0.1 cycles/m,
with the class GEOMETRIC MEAN Gd(n0) (class C: 256e-6 m^3, not the 512e-6 upper limit).
"""
import math

import numpy as np
import pytest
from qcar.models import road as roads
from qcar.models.road import RoadError, parse
from scipy.signal import welch

N0 = 0.1
GD0_C = 256e-6  # m^3, ISO 8608 class C geometric mean
DX = 0.05  # m, spatial sample step (Nyquist 10 cycles/m)


def profile(spec="iso8608:C", seed=3, dx=DX):
    r = parse(spec, seed=seed)
    period = 1.0 / r.dn  # one full period of the harmonic sum: no truncation
    return r, r.sample(0.0, dx, int(round(period / dx)))


def test_class_c_psd_matches_iso8608_target():
    _, z = profile()
    f, p = welch(z, fs=1.0 / DX, nperseg=4000)
    target = GD0_C * (np.maximum(f, 1e-12) / N0) ** -2.0
    for lo, hi in ((0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8), (0.8, 1.6), (1.6, 2.5)):
        m = (f >= lo) & (f < hi)
        ratio = np.mean(p[m] / target[m])
        assert ratio == pytest.approx(1.0, abs=0.10), f"octave {lo}-{hi} cycles/m: {ratio:.3f}"
    m = (f >= 0.05) & (f <= 2.5)
    slope, _ = np.polyfit(np.log(f[m]), np.log(p[m]), 1)
    assert slope == pytest.approx(-2.0, abs=0.05)


@pytest.mark.parametrize("cls,gd0", [("A", 16e-6), ("C", 256e-6), ("E", 4096e-6), ("H", 262144e-6)])
def test_class_levels_are_geometric_means(cls, gd0):
    # each class is 4x the previous in Gd, i.e. 2x in height: check the profile, not the table
    r = parse(f"iso8608:{cls}", seed=5)
    z = r.sample(0.0, DX, int(round(1.0 / r.dn / DX)))
    band = gd0 * N0 ** 2 * (1.0 / r.nmin - 1.0 / r.nmax)
    assert np.var(z) == pytest.approx(band, rel=1e-3)


@pytest.mark.parametrize("spec,dx", [("iso8608:C", DX), ("iso8608:C,nmin=0.02,nmax=1.5,dn=0.002", DX),
                                     ("iso8608:C,nmin=0.001,nmax=20,dn=0.0005", 0.02)])
def test_variance_equals_integral_of_target_psd_over_band(spec, dx):
    r, z = profile(spec, seed=11, dx=dx)
    band = GD0_C * N0 ** 2 * (1.0 / r.nmin - 1.0 / r.nmax)  # int_{nmin}^{nmax} Gd(n) dn
    # over one full period the sample variance is exact (no statistical error)
    assert np.mean(z) == pytest.approx(0.0, abs=1e-9)
    assert np.var(z) == pytest.approx(band, rel=2e-3)


def test_same_seed_same_road_bit_for_bit_and_other_seed_differs():
    a = parse("iso8608:C", seed=7).sample(-3.0, 0.011, 5000)
    b = parse("iso8608:C", seed=7).sample(-3.0, 0.011, 5000)
    c = parse("iso8608:C", seed=8).sample(-3.0, 0.011, 5000)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.std(a - c) > 0.5 * np.std(a)


def test_chirp_z_sampling_equals_direct_sum():
    r = parse("iso8608:D", seed=2)
    x0, dx, count = -12.3, 0.0111, 3000
    fast = r.sample(x0, dx, count)
    direct = r.height(x0 + dx * np.arange(count))
    assert np.max(np.abs(fast - direct)) < 1e-10
    assert np.std(direct) > 1e-3  # a real profile, not zeros


def test_velocity_psd_formula():
    r = parse("iso8608:C")
    v = 40 / 3.6
    assert r.velocity_psd(v) == pytest.approx(4 * math.pi ** 2 * N0 ** 2 * GD0_C * v, rel=1e-12)


def test_bump_is_a_circular_arc():
    h, l = 0.05, 0.5
    r = parse(f"bump:h={h},l={l}")
    x = np.linspace(-0.2, 0.7, 9001)
    z = r.height(x)
    radius = (l ** 2 / 4 + h ** 2) / (2 * h)
    inside = (x > 0) & (x < l)
    # every point of the hump lies on the circle centred at (l/2, h - R)
    dist = np.hypot(x[inside] - l / 2, z[inside] - (h - radius))
    assert np.allclose(dist, radius, atol=1e-12)
    assert z.max() == pytest.approx(h, abs=1e-9)
    assert np.all(z[~inside] == 0.0)


@pytest.mark.parametrize("spec", ["bump:h=1,l=0.5", "bump:h=0.2500001,l=0.5", "bump:h=0.3"])
def test_a_bump_taller_than_half_its_chord_is_refused(spec):
    """A circular arc over a chord l holds at most a half circle, h <= l/2. A taller 'arc' is no
    function of x over the chord; drawn as one it starts with a step of 2(h - R), 0.94 m for
    h = 1, l = 0.5 (R = (l^2/4 + h^2) / (2h))."""
    with pytest.raises(RoadError, match=r"h <= l/2"):
        parse(spec)


def test_a_half_circle_bump_is_a_hump_that_starts_at_zero():
    h, l = 0.25, 0.5
    r = parse(f"bump:h={h},l={l}")
    x = np.array([0.0, 0.05, 0.25, 0.45, 0.5])
    # a half circle of radius l/2 centred at (l/2, 0): z = sqrt(x (l - x))
    assert np.allclose(r.height(x), np.sqrt(x * (l - x)), atol=1e-12)
    assert r.height(np.array([0.0]))[0] == 0.0 and r.height(np.array([0.25]))[0] == pytest.approx(h)


def test_step_sine_and_csv_profiles(tmp_path):
    step = parse("step:h=0.03")
    assert np.array_equal(step.height(np.array([-1.0, -1e-9, 0.0, 5.0])), [0, 0, 0.03, 0.03])
    sine = parse("sine:a=0.02,wl=4")
    x = np.array([-1.0, 0.0, 1.0, 2.0, 3.0])
    assert np.allclose(sine.height(x), [0.0, 0.0, 0.02, 0.0, -0.02], atol=1e-15)
    path = tmp_path / "p.csv"
    path.write_text("x,z\n10,0\n11,0.01\n13,0.03\n")
    prof = parse(f"csv:{path}")
    assert prof.length == pytest.approx(3.0)
    # the car starts at the first x; linear in between
    assert np.allclose(prof.height(np.array([0.0, 0.5, 2.0, 3.0])), [0.0, 0.005, 0.02, 0.03])


@pytest.mark.parametrize("spec", ["iso8608:Z", "iso8608:C,nmin=-1", "iso8608:C,nmax=0.001",
                                  "bump:h=0", "bump:h=0.05,l=-1", "bump:h=abc", "sine:wl=0",
                                  "gravel:3", "csv:", "step:h=inf"])
def test_bad_specs_raise_road_error(spec):
    with pytest.raises(RoadError):
        parse(spec)


def test_bad_csv_profiles(tmp_path):
    nox = tmp_path / "nox.csv"
    nox.write_text("d,z\n0,0\n1,0\n")
    dec = tmp_path / "dec.csv"
    dec.write_text("x,z\n0,0\n2,0\n1,0\n")
    with pytest.raises(RoadError, match="x"):
        roads.read_profile(str(nox), "csv")
    with pytest.raises(RoadError, match="increasing"):
        roads.read_profile(str(dec), "csv")
    with pytest.raises(RoadError, match="no such file"):
        parse(f"csv:{tmp_path / 'missing.csv'}")
