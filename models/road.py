"""Road profiles: ISO 8608 random roads and deterministic inputs.

A road is a height ``z(x)`` (m) along the travelled distance ``x`` (m);
:meth:`Road.height` evaluates it, and :func:`parse` reads the CLI's road spec.

Road specs
----------
``iso8608:C``            ISO 8608 class A-H random road; options
                         ``iso8608:C,nmin=0.011,nmax=2.83,dn=0.001``
                         (band limits and spacing in cycles/m).
``bump:h=0.05,l=0.5``    circular hump (arc) of height ``h`` (m) and chord
                         length ``l`` (m), starting at x = 0; h <= l/2
                         (at most a half circle).
``step:h=0.05``          step of height ``h`` (m) at x = 0.
``sine:a=0.01,wl=5``     ``a sin(2 pi x / wl)`` for x >= 0, amplitude ``a``
                         (m), wavelength ``wl`` (m); flat before.
``csv:PATH``             measured profile, columns ``x`` (m, increasing) and
                         ``z`` (m), linearly interpolated; the car starts at
                         the first ``x``.

Before x = 0 a deterministic road is flat at its height at x = 0 (so the
car waits settled on it); an ISO 8608 road continues its random profile.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import RoadError

#: ISO 8608 geometric-mean Gd(n0) per class (m^3), at n0 = 0.1 cycles/m.
ISO8608_GD0: dict[str, float] = {
    c: 16e-6 * 4 ** i for i, c in enumerate("ABCDEFGH")
}
N0 = 0.1  # cycles/m

#: Most harmonics of an ISO 8608 road, ``(nmax - nmin) / dn + 1`` (the default band
#: has 2,820); each costs 24 bytes, and every evaluation touches all of them.
MAX_HARMONICS = 1_000_000


@dataclass(frozen=True)
class Road:
    """Base class: a road height profile ``z(x)``."""

    spec: str

    def height(self, x: np.ndarray) -> np.ndarray:
        """Road height (m) at distances ``x`` (m)."""
        raise NotImplementedError

    def sample(self, x0: float, dx: float, count: int) -> np.ndarray:
        """Heights (m) on the uniform grid ``x0 + dx k``, k = 0..count-1."""
        return self.height(x0 + dx * np.arange(count))

    def slope(self, x: np.ndarray) -> np.ndarray:
        """Road slope dz/dx (-) at ``x`` (m), by central difference over 1 mm."""
        x = np.asarray(x, dtype=float)
        return (self.height(x + 5e-4) - self.height(x - 5e-4)) / 1e-3

    def sample_slope(self, x0: float, dx: float, count: int) -> np.ndarray:
        """Slopes (-) on the uniform grid ``x0 + dx k``, k = 0..count-1."""
        return self.slope(x0 + dx * np.arange(count))

    @property
    def length(self) -> float:
        """Usable length (m) from x = 0; ``inf`` for unbounded roads."""
        return math.inf

    @property
    def random(self) -> bool:
        """True for a stationary random (ISO 8608) road."""
        return False


def chirp_z(c: np.ndarray, count: int, theta: float) -> np.ndarray:
    """``X_k = sum_i c_i exp(j theta i k)`` for k = 0..count-1 (Bluestein, numpy FFT).

    The chirp z-transform on the unit circle (``scipy.signal.czt`` with
    ``w = exp(j theta)``, ``a = 1``), written with numpy so that the model path
    does not import scipy.signal (0.8 s). Uses ``i k = (i^2 + k^2 - (k - i)^2) / 2``;
    the squares are exact integers, so the chirp phases are accurate to ~1e-16
    of their size (about 1e-13 rad for the default scenario).
    """
    c = np.asarray(c, dtype=complex)
    n = c.size
    size = 1 << int(n + count - 2).bit_length()  # power of two >= n + count - 1
    k = np.arange(max(n, count), dtype=np.int64)
    chirp = np.exp(0.5j * theta * (k * k).astype(float))
    a = np.zeros(size, dtype=complex)
    a[:n] = c * chirp[:n]
    b = np.zeros(size, dtype=complex)
    b[:count] = chirp[:count].conj()
    if n > 1:
        b[size - n + 1:] = chirp[1:n][::-1].conj()
    return np.fft.ifft(np.fft.fft(a) * np.fft.fft(b))[:count] * chirp[:count]


@dataclass(frozen=True)
class ISO8608Road(Road):
    """ISO 8608 random road by harmonic superposition.

    ``z(x) = sum_i sqrt(2 Gd_i dn_i) cos(2 pi n_i x + phi_i)`` with
    ``Gd(n) = Gd(n0) (n/n0)^-2``, harmonics ``n_i`` over ``nmin..nmax`` in
    steps ``dn`` and phases uniform on [0, 2 pi) from
    ``numpy.random.default_rng(seed)``. Harmonic ``i`` carries the exact
    integral ``Gd_i dn_i`` of ``Gd`` over its cell (midpoints between
    harmonics, clipped to the band; the two end cells are half cells), so
    the profile's variance equals the integral of ``Gd`` over
    ``nmin..nmax`` exactly. (The plain ``Gd(n_i) dn`` puts a full cell at
    each band edge: 4.7 % too much variance for the default band.)
    The profile repeats every ``1/dn`` metres.
    """

    road_class: str = "C"
    seed: int = 1
    nmin: float = 0.011
    nmax: float = 2.83
    dn: float = 0.001

    @property
    def gd0(self) -> float:
        """Gd(n0) of the class (m^3)."""
        return ISO8608_GD0[self.road_class]

    @property
    def random(self) -> bool:
        """True: an ISO 8608 road is stationary random."""
        return True

    def harmonics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Spatial frequencies (cycles/m), amplitudes (m) and phases (rad), built once."""
        cached = self.__dict__.get("_harmonics")
        if cached is None:
            cached = self._build_harmonics()
            for a in cached:
                a.setflags(write=False)  # shared by every call: nobody may change them
            object.__setattr__(self, "_harmonics", cached)  # a cache, not a field
        return cached

    def _build_harmonics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        count = int(math.floor((self.nmax - self.nmin) / self.dn + 1e-9)) + 1
        n = self.nmin + self.dn * np.arange(count)
        # cell edges: midpoints between harmonics, the band limits at the ends
        edges = np.concatenate([[self.nmin], n[:-1] + 0.5 * self.dn, [self.nmax]])
        power = self.gd0 * N0 ** 2 * (1.0 / edges[:-1] - 1.0 / edges[1:])  # int Gd dn per cell
        amp = np.sqrt(2.0 * power)
        phase = np.random.default_rng(self.seed).uniform(0.0, 2.0 * math.pi, count)
        return n, amp, phase

    def height(self, x: np.ndarray) -> np.ndarray:
        """Road height (m) at distances ``x`` (m): the sum of the harmonics."""
        n, amp, phase = self.harmonics()
        x = np.asarray(x, dtype=float)
        out = np.empty(x.shape)
        flat, res = x.reshape(-1), out.reshape(-1)
        block = 512  # bounds the temporary (block x harmonics) array
        for i in range(0, flat.size, block):
            arg = 2.0 * math.pi * np.outer(flat[i:i + block], n) + phase
            res[i:i + block] = np.cos(arg) @ amp
        return out

    def sample(self, x0: float, dx: float, count: int) -> np.ndarray:
        """Heights (m) on the uniform grid ``x0 + dx k``, k = 0..count-1.

        The same sum as :meth:`height`, evaluated with a chirp z-transform
        (FFT-based, differs from the direct sum by ~1e-12 m).
        """
        return self._czt(x0, dx, count, 1.0)

    def sample_slope(self, x0: float, dx: float, count: int) -> np.ndarray:
        """Exact slopes (-) on the uniform grid ``x0 + dx k`` (chirp z-transform)."""
        n, _, _ = self.harmonics()
        return self._czt(x0, dx, count, 2j * math.pi * n)

    def _czt(self, x0: float, dx: float, count: int, factor) -> np.ndarray:
        """``Re sum_i factor_i A_i exp(j(2 pi n_i x + phi_i))`` on a uniform grid."""
        n, amp, phase = self.harmonics()
        c = factor * amp * np.exp(1j * (phase + 2.0 * math.pi * n * x0))
        k = np.arange(count)
        return np.real(np.exp(2j * math.pi * self.nmin * dx * k)
                       * chirp_z(c, count, 2.0 * math.pi * self.dn * dx))

    def slope(self, x: np.ndarray) -> np.ndarray:
        """Exact slope dz/dx (-) of the harmonic sum at ``x`` (m)."""
        n, amp, phase = self.harmonics()
        x = np.asarray(x, dtype=float)
        arg = 2.0 * math.pi * np.outer(x.reshape(-1), n) + phase
        return (-(np.sin(arg) @ (2.0 * math.pi * n * amp))).reshape(x.shape)

    def velocity_psd(self, speed: float) -> float:
        """One-sided PSD of road vertical velocity, ((m/s)^2/Hz), at ``speed`` (m/s).

        ``4 pi^2 n0^2 Gd(n0) V``: white noise for ``Gd ~ n^-2``.
        """
        return 4.0 * math.pi ** 2 * N0 ** 2 * self.gd0 * speed


@dataclass(frozen=True)
class BumpRoad(Road):
    """Circular hump: an arc of height ``h`` (m) over chord ``l`` (m) from x = 0, ``h <= l/2``."""

    h: float = 0.05
    l: float = 0.5

    def height(self, x):
        """Road height (m) at distances ``x`` (m): the arc on the chord, zero off it."""
        x = np.asarray(x, dtype=float)
        r = (self.l ** 2 / 4 + self.h ** 2) / (2 * self.h)
        inside = (x >= 0) & (x <= self.l)
        arc = np.sqrt(np.maximum(r ** 2 - (x - self.l / 2) ** 2, 0.0)) - (r - self.h)
        return np.where(inside, np.maximum(arc, 0.0), 0.0)


@dataclass(frozen=True)
class StepRoad(Road):
    """Step of height ``h`` (m) at x = 0."""

    h: float = 0.05

    def height(self, x):
        """Road height (m) at distances ``x`` (m): ``h`` from x = 0 on, zero before."""
        return np.where(np.asarray(x, dtype=float) >= 0, self.h, 0.0)


@dataclass(frozen=True)
class SineRoad(Road):
    """``a sin(2 pi x / wl)`` for x >= 0 (m); flat before."""

    a: float = 0.01
    wl: float = 5.0

    def height(self, x):
        """Road height (m) at distances ``x`` (m): the sine from x = 0 on, zero before."""
        x = np.asarray(x, dtype=float)
        return np.where(x >= 0, self.a * np.sin(2 * math.pi * x / self.wl), 0.0)


@dataclass(frozen=True)
class ProfileRoad(Road):
    """Measured profile: heights ``z`` (m) at increasing distances ``x`` (m)."""

    x: tuple = ()
    z: tuple = ()

    @property
    def length(self) -> float:
        """Usable length (m): the profile's span of distances."""
        return float(self.x[-1] - self.x[0])

    def height(self, x):
        """Road height (m) at distances ``x`` (m) from the profile's start, linearly interpolated."""
        xs = np.asarray(self.x)
        return np.interp(np.asarray(x, dtype=float) + xs[0], xs, np.asarray(self.z))


def _fields(text: str, spec: str, allowed: dict[str, type]) -> dict:
    out: dict = {}
    if not text:
        return out
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in allowed:
            raise RoadError(f"road '{spec}': unknown field '{item}' (fields: {', '.join(allowed)})")
        if key in out:  # the last one winning would hide the other
            raise RoadError(f"road '{spec}': field {key} is given twice")
        try:
            val = allowed[key](value)
        except ValueError:
            raise RoadError(f"road '{spec}': field {key} must be a number, got '{value}'") from None
        if not math.isfinite(val):
            raise RoadError(f"road '{spec}': field {key} must be finite")
        out[key] = val
    return out


def _positive(spec: str, **vals: float) -> None:
    for k, v in vals.items():
        if not v > 0:
            raise RoadError(f"road '{spec}': {k} must be > 0, got {v:g}")


def read_profile(path: str, spec: str) -> ProfileRoad:
    """Read a measured road CSV with columns ``x`` (m) and ``z`` (m)."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise RoadError(f"road '{spec}': no such file {path}")
    try:
        df = pd.read_csv(p)
    except Exception as exc:  # pandas raises several types for malformed CSV
        raise RoadError(f"road '{spec}': cannot read CSV: {exc}".splitlines()[0]) from None
    missing = [c for c in ("x", "z") if c not in df.columns]
    if missing:
        raise RoadError(f"road '{spec}': CSV lacks column(s) {', '.join(missing)} (needs x, z in m)")
    try:
        x = df["x"].to_numpy(dtype=float)
        z = df["z"].to_numpy(dtype=float)
    except ValueError:
        raise RoadError(f"road '{spec}': columns x and z must be numeric") from None
    if x.size < 2 or not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        raise RoadError(f"road '{spec}': needs at least 2 finite rows of x, z")
    if np.any(np.diff(x) <= 0):
        raise RoadError(f"road '{spec}': column x must be strictly increasing")
    return ProfileRoad(spec=spec, x=tuple(x), z=tuple(z))


def parse(spec: str, seed: int = 1) -> Road:
    """Build a road from a spec string (see the module docstring).

    Raises
    ------
    RoadError
        For an unknown kind, class or field, or a bad value.
    """
    kind, _, rest = spec.strip().partition(":")
    kind = kind.lower()
    if kind == "iso8608":
        cls, _, opts = rest.partition(",")
        cls = cls.strip().upper()
        if cls not in ISO8608_GD0:
            raise RoadError(f"road '{spec}': unknown ISO 8608 class '{cls}' (A-H)")
        f = _fields(opts, spec, {"nmin": float, "nmax": float, "dn": float})
        road = ISO8608Road(spec=spec, road_class=cls, seed=int(seed), **f)
        _positive(spec, nmin=road.nmin, dn=road.dn)
        if road.nmax <= road.nmin:
            raise RoadError(f"road '{spec}': nmax must exceed nmin")
        count = (road.nmax - road.nmin) / road.dn + 1
        if count > MAX_HARMONICS:
            raise RoadError(f"road '{spec}': (nmax - nmin) / dn + 1 is {count:.3g} harmonics "
                            f"(about {count * 24 / 1e9:.3g} GB); at most {MAX_HARMONICS:,}: "
                            "raise dn or narrow the band")
        return road
    if kind == "bump":
        f = _fields(rest, spec, {"h": float, "l": float})
        road = BumpRoad(spec=spec, **f)
        _positive(spec, h=road.h, l=road.l)
        if road.h > road.l / 2:
            # a taller arc on the chord is more than a half circle: not a function of x over the
            # chord, and :meth:`BumpRoad.height` would start it with a step
            raise RoadError(f"road '{spec}': h = {road.h:g} m is more than half the chord l = {road.l:g} m; "
                            "a circular hump's arc over its chord is at most a half circle (h <= l/2)")
        return road
    if kind == "step":
        f = _fields(rest, spec, {"h": float})
        return StepRoad(spec=spec, **f)
    if kind == "sine":
        f = _fields(rest, spec, {"a": float, "wl": float})
        road = SineRoad(spec=spec, **f)
        _positive(spec, wl=road.wl)
        return road
    if kind == "csv":
        if not rest:
            raise RoadError("road 'csv:': give a path, csv:PATH")
        return read_profile(rest, spec)
    raise RoadError(f"unknown road kind '{kind}' in '{spec}' (iso8608, bump, step, sine, csv)")
