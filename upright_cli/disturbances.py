"""Simulator-only disturbances (docs/design.md §Disturbances): what the real world does to a
plan that the controller does not know about. The controller keeps the arrangement file's
nominal values throughout, as it would with real objects.

- ``mu_scale`` F: every simulated friction coefficient is F × the file's mu.
- ``mass_error`` R: each object's true mass (and inertia, same shape) is its nominal value
  times a factor drawn uniformly from [1 − R, 1 + R].
- ``com_error`` D [m]: each object's true CoM is moved by an offset whose components are drawn
  uniformly from [−D, D] (object frame).
- ``pose_error`` D [m]: each object starts off its nominal placement by a horizontal offset
  (tray frame x, y) drawn uniformly from [−D, D], on top of its parent's.
- ``vibration`` A [m/s²]: a band-limited (5–30 Hz) horizontal velocity disturbance of the base
  whose size grows with the base's speed: at 1 m/s it gives the EE an RMS acceleration of about
  A (an adaptive gain holds the level at the EE; see :class:`BaseVibration`).
- ``tracking_lag`` TAU [s]: the joints follow the velocity command through a first-order lag
  of TAU, the command sampled at 125 Hz (zero-order hold), as a velocity-controlled robot's
  low-level loop does.

Each random draw comes from its own generator seeded by (run seed, disturbance), so switching
one disturbance on never changes the draws of another, nor the run's other random numbers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

#: Band of the base vibration [Hz].
VIBRATION_BAND = (5.0, 30.0)
#: Rate of the low-level velocity commands under ``tracking_lag`` [Hz] (the authors' UR10).
COMMAND_RATE = 125.0
#: Cut-off of the high-pass filter that separates vibration from motion in the measured EE
#: acceleration [Hz] (the planned motion lives below 2 Hz, the vibration above 5 Hz).
HIGH_PASS = 3.0

_STREAMS = {"mass": 1, "com": 2, "pose": 3, "vibration": 4}


@dataclass(frozen=True)
class Disturbances:
    """The disturbance settings of a run (0 / None: off)."""

    mu_scale: float = 1.0
    mass_error: float = 0.0
    com_error: float = 0.0  # [m]
    pose_error: float = 0.0  # [m]
    vibration: float = 0.0  # [m/s²] RMS EE acceleration at 1 m/s base speed
    tracking_lag: float | None = None  # [s]; None: ideal tracking at the physics rate

    def as_dict(self) -> dict:
        return {"mu_scale": self.mu_scale, "mass_error": self.mass_error, "com_error_m": self.com_error,
                "pose_error_m": self.pose_error, "vibration_mps2": self.vibration, "tracking_lag_s": self.tracking_lag}


#: The disturbance run options (``SimOptions`` fields of the same names) and their nominal values.
NOMINAL = {f.name: f.default for f in dataclasses.fields(Disturbances)}


@dataclass(frozen=True)
class BodyErrors:
    """The true body of each object, drawn for one run: mass factor, CoM offset (3,) in the
    object frame [m], horizontal placement offset (2,) in the tray frame [m], by name."""

    mass_factor: dict[str, float] = field(default_factory=dict)
    com_offset_o: dict[str, np.ndarray] = field(default_factory=dict)
    pose_offset_e: dict[str, np.ndarray] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"mass_factor": dict(self.mass_factor),
                "com_offset_m": {n: v.tolist() for n, v in self.com_offset_o.items()},
                "pose_offset_m": {n: v.tolist() for n, v in self.pose_offset_e.items()}}


def _rng(seed: int, stream: str) -> np.random.Generator:
    return np.random.default_rng([seed, _STREAMS[stream]])


def draw_body_errors(d: Disturbances, names: list[str], parents: dict[str, str], seed: int) -> BodyErrors:
    """Draw every object's true mass, CoM and placement for a run (zero errors when off).
    ``names`` in placement order (parents first); ``parents`` maps each to its parent."""
    rm, rc, rp = _rng(seed, "mass"), _rng(seed, "com"), _rng(seed, "pose")
    mass = {n: float(1.0 + d.mass_error * rm.uniform(-1, 1)) for n in names}
    com = {n: d.com_error * rc.uniform(-1, 1, 3) for n in names}
    pose: dict[str, np.ndarray] = {}
    for n in names:
        own = d.pose_error * rp.uniform(-1, 1, 2)
        pose[n] = own + pose.get(parents.get(n, ""), np.zeros(2))  # an object moves with its support
    return BodyErrors(mass, com, pose)


def band_limited(n: int, h: float, band: tuple[float, float], rng: np.random.Generator, dims: int = 2) -> np.ndarray:
    """Gaussian noise of ``n`` samples at step h [s] limited to ``band`` [Hz] (FFT mask), each
    of ``dims`` columns scaled so that the vector's RMS is 1. Shape (n, dims)."""
    white = rng.standard_normal((n, dims))
    spec = np.fft.rfft(white, axis=0)
    f = np.fft.rfftfreq(n, h)
    spec[(f < band[0]) | (f > band[1])] = 0.0
    x = np.fft.irfft(spec, n=n, axis=0)
    rms = math.sqrt(float(np.mean(np.sum(x**2, axis=1)))) or 1.0
    return x / rms


class BaseVibration:
    """The base's velocity disturbance δv(t) = g A |v_b(t)| w(t) [m/s], with w the time integral
    of a unit-RMS band-limited acceleration, so that δv's derivative has an RMS of g A at a base
    speed of 1 m/s.

    The arm between base and tray has its own dynamics (in PyBullet its servoed joints amplify
    base shaking about threefold in this band), so the level A is held at the EE instead: the
    gain g adapts (:meth:`observe`) until the RMS of the tray's high-passed acceleration per unit
    RMS base speed, over the last :data:`WINDOW` seconds, is A."""

    WINDOW = 1.0  # [s]

    def __init__(self, level: float, duration: float, h: float, seed: int, gain: float = 1.0 / 3.0):
        from scipy.signal import butter

        self.level, self.h, self.gain = level, h, gain
        n = int(math.ceil(duration / h)) + 2
        a = band_limited(n, h, VIBRATION_BAND, _rng(seed, "vibration"))
        w = np.cumsum(a, axis=0) * h
        self._w = w - w.mean(axis=0)  # the band has no DC: keep the integral centred
        self._sos = butter(2, HIGH_PASS, btype="highpass", fs=1.0 / h, output="sos")
        self._zi = np.zeros((self._sos.shape[0], 2, 3))
        self._v_prev = None
        self._ea = self._ev = 0.0

    def velocity(self, step: int, base_speed: float) -> np.ndarray:
        """δv (2,) [m/s] at physics step ``step`` for a base moving at ``base_speed`` [m/s]."""
        return self.gain * self.level * base_speed * self._w[min(step, len(self._w) - 1)]

    def observe(self, v_tray: np.ndarray, base_speed: float) -> None:
        """Feed the tray's velocity (3,) [m/s] and the base speed [m/s] of a physics step; adapt
        the gain toward the level once the base has moved enough to measure it."""
        from scipy.signal import sosfilt

        if self._v_prev is None:
            self._v_prev = np.array(v_tray, float)
            return
        a = (np.asarray(v_tray) - self._v_prev) / self.h
        self._v_prev = np.array(v_tray, float)
        hp, self._zi = sosfilt(self._sos, a[None, :], axis=0, zi=self._zi)
        lam = self.h / self.WINDOW
        self._ea += lam * (float(hp[0] @ hp[0]) - self._ea)
        self._ev += lam * (base_speed**2 - self._ev)
        if self._ev > 0.05**2 and self._ea > 0:
            ratio = math.sqrt(self._ea / self._ev)
            self.gain *= min(1.002, max(0.998, (self.level / ratio) ** 0.01))


class TrackingLag:
    """Joint velocities that follow the command through a first-order lag of ``tau`` [s], the
    command held for 1/COMMAND_RATE between samples; ``q`` is the lagged velocity's integral
    (the servo's position reference). Stepped at the physics rate h [s]."""

    def __init__(self, tau: float, h: float, q0: np.ndarray):
        self.tau, self.h = tau, h
        self.every = max(1, int(round(1.0 / (COMMAND_RATE * h))))
        self.v = np.zeros_like(q0, dtype=float)
        self.q = np.array(q0, dtype=float)
        self._held = np.zeros_like(self.v)

    def step(self, k: int, v_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(velocity, position) references after physics step ``k`` for command ``v_cmd``."""
        if k % self.every == 0:
            self._held = np.array(v_cmd, dtype=float)
        # exact discretisation of v' = (v_held - v) / tau over one step (tau = 0: no lag)
        alpha = 1.0 if self.tau <= 0 else 1.0 - math.exp(-self.h / self.tau)
        v_new = self.v + alpha * (self._held - self.v)
        self.q = self.q + 0.5 * self.h * (self.v + v_new)
        self.v = v_new
        return self.v, self.q


def high_pass_rms(v: np.ndarray, h: float, cutoff: float = HIGH_PASS) -> float:
    """RMS [m/s²] of the high-passed acceleration of a velocity series v (n, 3) [m/s] sampled
    at h [s]: the vibration part of the motion (4th-order Butterworth, zero phase)."""
    from scipy.signal import butter, sosfiltfilt

    if len(v) < 64:
        return math.nan
    a = np.diff(v, axis=0) / h
    sos = butter(4, cutoff, btype="highpass", fs=1.0 / h, output="sos")
    hp = sosfiltfilt(sos, a, axis=0)
    return math.sqrt(float(np.mean(np.sum(hp**2, axis=1))))
