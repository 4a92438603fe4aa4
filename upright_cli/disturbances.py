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
- ``com_offset`` (DX, DY, DZ) [m]: each object's true CoM is moved by exactly this offset (object
  frame), or only that of ``com_offset_object`` when it names one; added to any ``com_error``
  draw. A chosen point, where ``com_error`` draws a random one.
- ``inertia_scale`` S: each object's true inertia about its CoM is S × nominal (its mass is
  not changed: the mass distribution is more, or less, concentrated).
- ``vibration`` A [m/s²]: a band-limited (5–30 Hz) horizontal velocity disturbance of the base
  whose size grows with the base's speed: at 1 m/s it gives the EE an RMS acceleration of about
  A (a base-to-EE gain adapted on the EE's measured level; see :class:`BaseVibration`).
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
#: Base speed [m/s] from which the vibration's level is measured and adapted.
MOVING = 0.1
#: Spacing of the vibration's tones [Hz]: 11 tones across the band, a period of 0.4 s.
TONE_SPACING = 2.5
#: Base-to-EE gain of the vibration: the fraction of the requested EE level put into the base
#: (see :class:`BaseVibration`).
EE_GAIN = 0.15
#: The windowed EE level the gain is adapted to, as a fraction of the requested level: the
#: arm's ring-down puts a whole motion's level about 25 % above it (see :class:`BaseVibration`).
RING_DOWN = 0.8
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
    com_offset: tuple[float, float, float] | None = None  # [m], object frame; None: none
    com_offset_object: str | None = None  # the one object com_offset moves; None: every object
    inertia_scale: float = 1.0

    def as_dict(self) -> dict:
        return {"mu_scale": self.mu_scale, "mass_error": self.mass_error, "com_error_m": self.com_error,
                "pose_error_m": self.pose_error, "vibration_mps2": self.vibration, "tracking_lag_s": self.tracking_lag,
                "com_offset_m": None if self.com_offset is None else list(self.com_offset),
                "com_offset_object": self.com_offset_object, "inertia_scale": self.inertia_scale}


#: The disturbance run options (``SimOptions`` fields of the same names) and their nominal values.
NOMINAL = {f.name: f.default for f in dataclasses.fields(Disturbances)}
#: What a robustness study varies: the disturbances and a fixed latency (the run option
#: ``latency`` as a delay in seconds), with their nominal values; ``com_offset_object`` says
#: which object ``com_offset`` moves, and is no disturbance of its own.
SWEPT = {**{k: v for k, v in NOMINAL.items() if k != "com_offset_object"}, "latency": "none"}


@dataclass(frozen=True)
class BodyErrors:
    """The true body of each object, drawn for one run: mass factor, CoM offset (3,) in the
    object frame [m], horizontal placement offset (2,) in the tray frame [m], by name."""

    mass_factor: dict[str, float] = field(default_factory=dict)
    com_offset_o: dict[str, np.ndarray] = field(default_factory=dict)
    pose_offset_e: dict[str, np.ndarray] = field(default_factory=dict)
    inertia_factor: dict[str, float] = field(default_factory=dict)  # on top of the mass factor

    def as_dict(self) -> dict:
        return {"mass_factor": dict(self.mass_factor),
                "com_offset_m": {n: v.tolist() for n, v in self.com_offset_o.items()},
                "pose_offset_m": {n: v.tolist() for n, v in self.pose_offset_e.items()},
                "inertia_factor": dict(self.inertia_factor)}


def _rng(seed: int, stream: str) -> np.random.Generator:
    return np.random.default_rng([seed, _STREAMS[stream]])


def draw_body_errors(d: Disturbances, names: list[str], parents: dict[str, str], seed: int) -> BodyErrors:
    """Draw every object's true mass, CoM and placement for a run (zero errors when off), and
    add the exact CoM offset and inertia scale. ``names`` in placement order (parents first);
    ``parents`` maps each to its parent. Raises UprightError when ``com_offset_object`` names
    no object of the arrangement."""
    from .errors import UprightError

    if d.com_offset_object is not None and d.com_offset_object not in names:
        raise UprightError(f"option 'com_offset_object': no object '{d.com_offset_object}' in the arrangement "
                           f"(objects: {', '.join(names)})")
    rm, rc, rp = _rng(seed, "mass"), _rng(seed, "com"), _rng(seed, "pose")
    mass = {n: float(1.0 + d.mass_error * rm.uniform(-1, 1)) for n in names}
    com = {n: d.com_error * rc.uniform(-1, 1, 3) for n in names}
    if d.com_offset is not None:
        for n in names:
            if d.com_offset_object in (None, n):
                com[n] = com[n] + np.asarray(d.com_offset, float)
    pose: dict[str, np.ndarray] = {}
    for n in names:
        own = d.pose_error * rp.uniform(-1, 1, 2)
        pose[n] = own + pose.get(parents.get(n, ""), np.zeros(2))  # an object moves with its support
    return BodyErrors(mass, com, pose, {n: float(d.inertia_scale) for n in names})


def multisine(t: float, freqs: np.ndarray, phases: np.ndarray, senses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal random-phase multisine of circular tones and its time integral at time t [s]:
    a(t) = Σ_k ŝ (sin θ_k, σ_k cos θ_k) with θ_k = 2π f_k t + φ_k, and
    w(t) = ∫ a dt = Σ_k ŝ (−cos θ_k, σ_k sin θ_k) / (2π f_k), with ŝ = 1/√K for K tones, so that
    a (2,) has an RMS of exactly 1 over any whole number of periods. Each tone turns in a
    circle (sense σ_k = ±1), so it shakes every horizontal direction equally: the arm's response,
    which differs between directions, then does not depend on the phases.

    freqs: tone frequencies [Hz], phases [rad] and senses (±1), each shape (K,)."""
    th = 2 * np.pi * freqs * t + phases
    s = 1.0 / math.sqrt(len(freqs))
    sin, cos = np.sin(th), senses * np.cos(th)
    om = 2 * np.pi * freqs
    return s * np.array([sin.sum(), cos.sum()]), s * np.array([(-np.cos(th) / om).sum(), (senses * np.sin(th) / om).sum()])


class BaseVibration:
    """The base's horizontal velocity disturbance δv(t) = g A |v_b(t)| w(t) [m/s]: w is the time
    integral of a unit-RMS multisine acceleration of circular tones (every :data:`TONE_SPACING`
    Hz across :data:`VIBRATION_BAND`, phases and senses seeded; :func:`multisine`), so that δv's
    derivative has an RMS of g A at a base speed |v_b| of 1 m/s.

    Why this signal: the base moves for only about 1.5 s of a 10 s run. Over such a window the
    RMS of filtered Gaussian noise varies from seed to seed; a multisine's, with a period of
    0.4 s, does not. And the arm's response differs between horizontal directions, so tones that
    shake along a seeded line gave seeds levels 1.0-1.6 times apart; circular tones shake every
    direction alike (seeds then agree within ±5 %).

    The level A is measured at the EE, not assumed from the base. Between base and tray, the
    arm's servoed joints amplify base shaking in this band five- to eightfold; PyBullet holds
    them only as stiffly as its constraint solver converges. The amount depends on the
    configuration and the load, and the arm takes a few tenths of a second to ring up and about
    a second to ring down. So the gain g starts at :data:`EE_GAIN` (about the inverse of the
    median amplification) and adapts (:meth:`observe`): the RMS of the tray's high-passed
    acceleration per unit RMS base speed over the last :data:`WINDOW` seconds is driven to
    :data:`RING_DOWN` × A. The factor is there because the EE keeps ringing while the base slows,
    which puts the level over a whole motion about 25 % above the windowed one. The summary
    reports that whole-motion level (:func:`measured_vibration`). Calibration: 30 runs (bottle
    full and robust; cups, arch and wedge robust; A = 2 and 4 m/s²; seeds 0-2; 3 s) realised
    0.88-1.18 × A (test: ``tests/test_disturbances.py``)."""

    WINDOW = 0.2  # [s] of the running level estimate
    ADAPT = 0.5  # [s] time constant of the gain's adaptation
    GAIN_RANGE = 4.0  # the gain stays within [EE_GAIN / 4, 4 EE_GAIN]

    def __init__(self, level: float, seed: int, h: float):
        self.level, self.h = level, h
        self.gain = EE_GAIN
        self.freqs = np.arange(VIBRATION_BAND[0], VIBRATION_BAND[1] + 1e-9, TONE_SPACING)
        rng = _rng(seed, "vibration")
        self.phases = rng.uniform(0.0, 2 * np.pi, len(self.freqs))
        self.senses = rng.choice([-1.0, 1.0], len(self.freqs))
        self._sos = high_pass_filter(h)
        self._zi = np.zeros((self._sos.shape[0], 2, 3))
        self._v_prev: np.ndarray | None = None
        self._ea = self._ev = 0.0  # running means of |a_hp|² and |v_b|² over the last WINDOW

    def velocity(self, t: float, base_speed: float) -> np.ndarray:
        """δv (2,) [m/s] at time t [s] for a base moving at ``base_speed`` [m/s]."""
        return self.gain * self.level * base_speed * multisine(t, self.freqs, self.phases, self.senses)[1]

    def observe(self, v_tray: np.ndarray, base_speed: float) -> None:
        """Feed the tray's velocity (3,) [m/s] and the base speed [m/s] after a physics step;
        adapt the gain toward the level while the base moves fast enough to measure it."""
        from scipy.signal import sosfilt

        v_tray = np.array(v_tray, dtype=float)
        if self._v_prev is None:
            self._v_prev = v_tray
            return
        a = (v_tray - self._v_prev) / self.h
        self._v_prev = v_tray
        hp, self._zi = sosfilt(self._sos, a[None, :], axis=0, zi=self._zi)
        lam = self.h / self.WINDOW
        self._ea += lam * (float(hp[0] @ hp[0]) - self._ea)
        self._ev += lam * (base_speed**2 - self._ev)
        if self._ev >= MOVING**2 and self._ea > 0:
            ratio = math.sqrt(self._ea / self._ev)
            g = self.gain * (self.level * RING_DOWN / ratio) ** (self.h / self.ADAPT)
            self.gain = min(EE_GAIN * self.GAIN_RANGE, max(EE_GAIN / self.GAIN_RANGE, g))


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


def high_pass_filter(h: float) -> np.ndarray:
    """The high-pass filter (second-order sections) that separates vibration from motion in an
    acceleration sampled at h [s]: 4th-order Butterworth at :data:`HIGH_PASS` Hz."""
    from scipy.signal import butter

    return butter(4, HIGH_PASS, btype="highpass", fs=1.0 / h, output="sos")


def measured_vibration(v_tray: np.ndarray, base_speed: np.ndarray, h: float) -> dict:
    """The vibration as a run realised it, from the tray's velocity (n, 3) [m/s] after each
    physics step and the base's commanded speed (n,) [m/s] during it: the RMS of the tray's high-passed
    acceleration over the run [m/s²], and per unit base speed over the steps where the base
    moves at ≥ :data:`MOVING` m/s (the level ``vibration`` asks for; a standing base does not
    shake, and the ratio is undefined there). The filter is causal, as in
    :meth:`BaseVibration.observe`, so that this is the ratio the gain was adapted on."""
    from scipy.signal import sosfilt

    nan = math.nan
    if len(v_tray) < 2:
        return {"ee_hp_accel_rms_mps2": nan, "base_speed_rms_mps": nan, "ee_hp_accel_rms_per_base_speed": nan}
    hp = sosfilt(high_pass_filter(h), np.diff(np.asarray(v_tray, dtype=float), axis=0) / h, axis=0)
    a2 = np.sum(hp**2, axis=1)
    speed = np.asarray(base_speed, dtype=float)[1:]
    moving = speed >= MOVING
    per_speed = math.sqrt(float(a2[moving].sum() / np.square(speed[moving]).sum())) if moving.any() else nan
    return {"ee_hp_accel_rms_mps2": math.sqrt(float(a2.mean())),
            "base_speed_rms_mps": math.sqrt(float(np.mean(np.square(speed)))),
            "ee_hp_accel_rms_per_base_speed": per_speed}
