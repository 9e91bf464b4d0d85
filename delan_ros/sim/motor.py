"""Motor model of the paper (section 3.1), sensor noise, sampling rates and the simulator presets.

The paper's friction (Eq. 7-9) lives on the motor side: tau_F = r (r k_v qd + tanh(r qd / eps) T_c),
T_c = T_dir where qd * tau >= 0 else T_rev, eps = 1e-3. On the joint side it is viscous friction
b = r^2 k_v plus an asymmetric Coulomb level r T_c; :func:`paper_friction_effects` gives those catalogue
parameters (the catalogue smooths sign(qd) with tanh(qd / 0.01) instead of tanh(r qd / eps)).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from delan_ros.data.recording import Recording

PAPER_EPS = 1e-3  # smoothing of the paper's Eq. 7 [rad/s on the motor side]
SENSOR_RATES_HZ: dict[str, float] = {"e-series": 500.0, "cb3": 125.0}
PRESETS: tuple[str, ...] = ("ideal", "realistic")


def paper_friction_effects(gear_ratio: np.ndarray, k_v: np.ndarray, t_dir: np.ndarray,
                           t_rev: np.ndarray) -> dict[str, dict[str, list[float]]]:
    """Catalogue effects (viscous_friction, asymmetric_coulomb) equal to Eq. 8 on the joint side."""
    r = np.asarray(gear_ratio, dtype=float)
    return {"viscous_friction": {"b": (r * r * np.asarray(k_v)).tolist()},
            "asymmetric_coulomb": {"t_dir": (r * np.asarray(t_dir)).tolist(),
                                   "t_rev": (r * np.asarray(t_rev)).tolist()}}


@dataclass(frozen=True)
class NoiseModel:
    """White Gaussian sensor noise (standard deviations; 0 = exact).

    Attributes:
        current: [A] per joint; position: [rad]; velocity: [rad/s]; force: [N]; torque: [N m].
    """

    current: float | tuple[float, ...] = 0.0
    position: float = 0.0
    velocity: float = 0.0
    force: float = 0.0
    torque: float = 0.0

    @property
    def is_zero(self) -> bool:
        return not (np.any(np.asarray(self.current)) or self.position or self.velocity
                    or self.force or self.torque)

    def apply(self, rec: Recording, rng: np.random.Generator) -> Recording:
        """A copy of ``rec`` with noise on q, qd, current and wrench (always draws, in that order)."""
        n = len(rec)
        q = rec.q + rng.normal(size=rec.q.shape) * self.position
        qd = rec.qd + rng.normal(size=rec.qd.shape) * self.velocity
        current = rec.current + rng.normal(size=rec.current.shape) * np.asarray(self.current, dtype=float)
        wrench = rec.wrench
        if wrench is not None:
            std = np.array([self.force] * 3 + [self.torque] * 3)
            wrench = wrench + rng.normal(size=(n, 6)) * std
        return replace(rec, q=q, qd=qd, current=current, wrench=wrench,
                       extras=dict(rec.extras), meta=dict(rec.meta))

    def to_dict(self) -> dict[str, Any]:
        return {"current": np.asarray(self.current, dtype=float).tolist(), "position": self.position,
                "velocity": self.velocity, "force": self.force, "torque": self.torque}


def downsample(rec: Recording, rate_hz: float) -> Recording:
    """Keep every k-th sample (k = source rate / rate_hz, an integer); no filtering (plain decimation)."""
    src = rec.rate_hz
    factor = src / rate_hz
    k = int(round(factor))
    if k < 1 or abs(factor - k) > 1e-6 * factor:
        raise ValueError(f"cannot downsample {src:g} Hz to {rate_hz:g} Hz: not an integer factor")
    if k == 1:
        return rec
    idx = np.arange(0, len(rec), k)

    def pick(a: Any) -> Any:  # an array, or None for a signal not recorded
        return None if a is None else a[idx].copy()
    return replace(rec, stamps=rec.stamps[idx].copy(), q=pick(rec.q), qd=pick(rec.qd),
                   current=pick(rec.current), wrench=pick(rec.wrench), tcp_pose=pick(rec.tcp_pose),
                   tcp_twist=pick(rec.tcp_twist), extras={n: v[idx].copy() for n, v in rec.extras.items()},
                   meta=dict(rec.meta))


@dataclass(frozen=True)
class Preset:
    """Effects (catalogue name -> parameters) and sensor noise of a simulated robot."""

    name: str
    effects: dict[str, dict[str, Any]] = field(default_factory=dict)
    noise: NoiseModel = NoiseModel()


def preset(name: str, gear_ratio: np.ndarray) -> Preset:
    """``ideal``: rigid body + drive gain only (the URsim analogue), no noise.

    ``realistic``: the paper's friction (Eq. 8, k_v = 2e-5 N m s/rad, T_dir = 0.02 N m, T_rev = 0.03 N m
    on the motor side, i.e. b ~ 0.2 N m s/rad, Coulomb 2-3 N m at the joint), reflected rotor
    inertia, a small current offset, and sensor noise of UR e-Series magnitude.
    """
    if name == "ideal":
        return Preset("ideal")
    if name == "realistic":
        r = np.asarray(gear_ratio, dtype=float)
        big = np.array([1, 1, 1, 0.4, 0.4, 0.4])  # wrist drives are smaller
        effects = paper_friction_effects(r, 2e-5 * big, 0.02 * big, 0.03 * big)
        effects["rotor_inertia"] = {"inertia": (r * r * 4e-5 * big).tolist()}
        effects["current_offset"] = {"offset": [0.02, -0.03, 0.015, 0.01, -0.01, 0.005]}
        noise = NoiseModel(current=0.03, position=2e-5, velocity=2e-3, force=0.1, torque=0.005)
        return Preset("realistic", effects, noise)
    raise ValueError(f"unknown preset '{name}': expected one of {', '.join(PRESETS)}")
