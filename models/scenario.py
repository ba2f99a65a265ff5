"""Driving scenario: road, speed, duration, seed and time grid."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import ScenarioError
from .road import Road, RoadError, parse
from .weighting import pad_seconds

#: Most samples (lead-in and evaluated window, ``(lead_in_s + duration_s) / dt``)
#: one simulation may have: 5 million, e.g. 83 minutes at the default 1 ms.
MAX_SAMPLES = 5_000_000
#: Memory per sample and design of one simulation (the states, the ISO filter and
#: the output signals, float64), for the size estimate in the message.
BYTES_PER_SAMPLE = 40 * 8


@dataclass(frozen=True)
class Scenario:
    """What the car drives over, and how the time axis is sampled.

    Attributes
    ----------
    road : str
        Road spec (see :mod:`models.road`). Default: the paper's random road,
        taken as ISO 8608 class C.
    speed_kmh : float
        Forward speed (km/h), > 0.
    duration_s : float
        Evaluated duration (s), > 0.
    seed : int
        Random-road phase seed.
    dt : float
        Sample step (s) of the exact discretisation and of all outputs.
    lead_in_s : float
        Lead-in (s) simulated before t = 0 and discarded, so that a random
        road shows no start transient. At t = -lead_in_s every mass is at the
        road height and moves with the road's vertical velocity (a rigid lift
        of the car with the road: springs unloaded), and the ISO 2631 filter
        starts at rest. Metrics cover 0 <= t <= duration_s only.
    """

    road: str = "iso8608:C"
    speed_kmh: float = 40.0
    duration_s: float = 4.0
    seed: int = 1
    dt: float = 0.001
    lead_in_s: float = 5.0

    def __post_init__(self) -> None:
        if not isinstance(self.road, str):
            raise ScenarioError(f"road must be a road spec string, got {self.road!r}")
        for name in ("speed_kmh", "duration_s", "dt", "lead_in_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ScenarioError(f"{name} must be a number, got {v!r}")
        for name in ("speed_kmh", "duration_s", "dt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ScenarioError(f"{name} must be a finite number > 0, got {v!r}")
        if not (math.isfinite(self.lead_in_s) and self.lead_in_s >= 0):
            raise ScenarioError(f"lead_in_s must be >= 0, got {self.lead_in_s!r}")
        samples = (self.lead_in_s + self.duration_s) / self.dt + 1
        # the ISO weighting pads the record with zeros (its impulse response's decay, less the
        # lead-in it discards): those samples are allocated too, so they count against the cap
        pad = pad_seconds("wk", self.lead_in_s) / self.dt
        if samples + pad > MAX_SAMPLES:
            raise ScenarioError(
                f"(lead_in_s + duration_s) / dt = ({self.lead_in_s:g} + {self.duration_s:g}) / "
                f"{self.dt:g} is {samples:.3g} samples (with the weighting's {pad * self.dt:.3g} s of zero "
                f"padding {samples + pad:.3g}), about {samples * BYTES_PER_SAMPLE / 1e9:.3g} GB per design; "
                f"at most {MAX_SAMPLES:,} samples: raise dt or shorten the drive")
        if self.dt > self.duration_s / 10:
            raise ScenarioError(f"dt={self.dt:g} s is too coarse for duration_s={self.duration_s:g} s")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ScenarioError(f"seed must be a whole number >= 0, got {self.seed!r}")

    @property
    def speed(self) -> float:
        """Forward speed (m/s)."""
        return self.speed_kmh / 3.6

    @property
    def steps(self) -> int:
        """Number of steps from t = 0 to t = duration_s."""
        return int(round(self.duration_s / self.dt))

    @property
    def lead_steps(self) -> int:
        """Number of lead-in steps before t = 0."""
        return int(round(self.lead_in_s / self.dt))

    def make_road(self) -> Road:
        """The road object, parsed once per scenario (a csv profile is read once,
        ISO 8608 harmonics built once); raises :class:`models.road.RoadError` on
        a bad spec."""
        road = self.__dict__.get("_road")
        if road is None:
            road = parse(self.road, self.seed)
            need = self.speed * self.duration_s
            if road.length < need:
                raise RoadError(
                    f"road '{self.road}' is {road.length:g} m long but {self.speed_kmh:g} km/h "
                    f"for {self.duration_s:g} s needs {need:g} m"
                )
            # a cache, not a field: equality, hashing and to_dict() ignore it
            object.__setattr__(self, "_road", road)
        return road

    def grid(self) -> np.ndarray:
        """Time (s) of every sample, lead-in included: ``-lead_in_s .. duration_s``."""
        return self.dt * np.arange(-self.lead_steps, self.steps + 1)

    def road_samples(self, road: Road | None = None) -> np.ndarray:
        """Road height (m) at every sample of :meth:`grid`."""
        road = road or self.make_road()
        n = self.lead_steps + self.steps + 1
        return road.sample(-self.lead_steps * self.dt * self.speed, self.dt * self.speed, n)

    def start_road(self, road: Road | None = None) -> tuple[float, float]:
        """Road height (m) and vertical velocity (m/s) under the tyre at t = -lead_in_s.

        The car starts there, rigidly lifted with the road (see the class
        docstring); the simulator and the optimizer share this definition.
        """
        road = road or self.make_road()
        x0 = np.array([-self.lead_steps * self.dt * self.speed])
        return float(road.height(x0)[0]), float(self.speed * road.slope(x0)[0])

    def to_dict(self) -> dict:
        """All fields, for provenance records."""
        return asdict(self)
