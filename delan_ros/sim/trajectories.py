"""Excitation trajectories: the paper's point-to-point sinusoid (Eq. 23) and multi-harmonic Fourier series.

Both are analytic (exact q, qd, qdd at any time) and respect the joint position limits and velocity
limits of params/<robot>.yaml, scaled by safety fractions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from delan_ros.robot.params import RobotParams

TRAJECTORY_KINDS: tuple[str, ...] = ("ptp", "fourier", "eq23")
DWELL_S = (0.3, 2.0)  # [s] holds between the moves of a rest-to-rest trajectory
MOVE_S = (0.8, 3.0)  # [s] duration of one move
MOVING_SHARE = 0.6  # chance that a joint moves in a move (the others hold)


@dataclass(frozen=True)
class PointToPoint:
    """Paper Eq. 23: q(t) = q0 + (qf - q0)/T (t - T/(2 pi) sin(2 pi t / T)); rest to rest in T [s]."""

    q0: np.ndarray
    qf: np.ndarray
    duration: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (N, 6) at times t (N,) [s] (held at qf after T)."""
        T = self.duration
        t = np.clip(np.asarray(t, dtype=float), 0.0, T)[:, None]
        w = 2 * np.pi / T
        slope = (self.qf - self.q0) / T
        q = self.q0 + slope * (t - np.sin(w * t) / w)
        qd = slope * (1 - np.cos(w * t))
        qdd = slope * w * np.sin(w * t)
        return q, qd, qdd

    @property
    def max_velocity(self) -> np.ndarray:
        """Peak |qd| per joint = 2 |qf - q0| / T (at t = T/2)."""
        return 2 * np.abs(self.qf - self.q0) / self.duration


@dataclass(frozen=True)
class RestToRest:
    """Rest-to-rest moves between dwells, as in a pick-and-place cell: segment k runs from
    ``knots[k]`` to ``knots[k + 1]`` [s] and takes each joint from ``goals[k]`` to ``goals[k + 1]``
    with the Eq. 23 profile (zero velocity and acceleration at both ends); a joint whose goals are
    equal holds (a dwell when all do). Held at the last goal after the last knot.

    Attributes:
        knots: (K + 1,) increasing times [s], knots[0] = 0; goals: (K + 1, 6) positions [rad].
    """

    knots: np.ndarray
    goals: np.ndarray

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (N, 6) at times t (N,) [s]."""
        t = np.clip(np.asarray(t, dtype=float), self.knots[0], self.knots[-1])
        k = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, self.knots.size - 2)
        T = (self.knots[k + 1] - self.knots[k])[:, None]
        s = (t - self.knots[k])[:, None]
        w = 2 * np.pi / T
        slope = (self.goals[k + 1] - self.goals[k]) / T
        q = self.goals[k] + slope * (s - np.sin(w * s) / w)
        qd = slope * (1 - np.cos(w * s))
        qdd = slope * w * np.sin(w * s)
        return q, qd, qdd

    @property
    def max_velocity(self) -> np.ndarray:
        """Peak |qd| per joint over all moves."""
        return np.max(2 * np.abs(np.diff(self.goals, axis=0)) / np.diff(self.knots)[:, None], axis=0)


@dataclass(frozen=True)
class Fourier:
    """Multi-harmonic excitation q(t) = q_c + sum_k a_k sin(k w t) + b_k cos(k w t) (w = 2 pi f_base).

    Attributes:
        q_center: (6,) offset [rad]; a, b: (K, 6) amplitudes [rad]; base_hz: fundamental [Hz].
    """

    q_center: np.ndarray
    a: np.ndarray
    b: np.ndarray
    base_hz: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (N, 6) at times t (N,) [s]."""
        t = np.asarray(t, dtype=float)
        k = np.arange(1, self.a.shape[0] + 1)
        w = 2 * np.pi * self.base_hz * k  # (K,)
        phase = t[:, None] * w[None, :]  # (N, K)
        s, c = np.sin(phase), np.cos(phase)
        q = self.q_center + s @ self.a + c @ self.b
        qd = (c * w) @ self.a - (s * w) @ self.b
        qdd = -(s * w**2) @ self.a - (c * w**2) @ self.b
        return q, qd, qdd

    @property
    def amplitude_bound(self) -> np.ndarray:
        """Upper bound of |q - q_c| per joint."""
        return np.abs(self.a).sum(0) + np.abs(self.b).sum(0)

    @property
    def velocity_bound(self) -> np.ndarray:
        """Upper bound of |qd| per joint."""
        w = 2 * np.pi * self.base_hz * np.arange(1, self.a.shape[0] + 1)
        return (w[:, None] * (np.abs(self.a) + np.abs(self.b))).sum(0)


Trajectory = PointToPoint | RestToRest | Fourier


def _limits(params: RobotParams, position_fraction: float,
            velocity_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    if not 0 < position_fraction <= 1 or not 0 < velocity_fraction <= 1:
        raise ValueError("position_fraction and velocity_fraction must be in (0, 1]")
    return params.position_limit * position_fraction, params.max_velocity * velocity_fraction


def random_ptp(params: RobotParams, duration: float, rng: np.random.Generator, *,
               position_fraction: float = 0.5, velocity_fraction: float = 0.5) -> PointToPoint:
    """Random Eq.-23 trajectory: q0, qf uniform in +-fraction * limit, peak speed within the limit.

    Args:
        params: robot parameters (position_limit, max_velocity).
        duration: T [s] > 0.
        rng: random generator.
        position_fraction: q0, qf in [-f, f] * position_limit.
        velocity_fraction: peak |qd| = 2 |qf - q0| / T <= f * max_velocity.
    """
    if not duration > 0:
        raise ValueError(f"duration must be > 0, got {duration}")
    qlim, vlim = _limits(params, position_fraction, velocity_fraction)
    q0 = rng.uniform(-qlim, qlim)
    reach = vlim * duration / 2  # largest |qf - q0| keeping the peak speed within vlim
    qf = rng.uniform(np.maximum(-qlim, q0 - reach), np.minimum(qlim, q0 + reach))
    return PointToPoint(q0, qf, float(duration))


def random_rest_to_rest(params: RobotParams, duration: float, rng: np.random.Generator, *,
                        position_fraction: float = 0.5, velocity_fraction: float = 0.5) -> RestToRest:
    """Random rest-to-rest motion covering ``duration`` [s]: moves of 0.8-3 s (:data:`MOVE_S`) in
    which each joint moves with chance 0.6 (at least one does; the others hold), each followed by a
    dwell of 0.3-2 s (:data:`DWELL_S`) with every joint at rest. Goals uniform in +-fraction *
    position_limit within the reach that keeps each move's peak speed within the velocity limit."""
    if not duration > 0:
        raise ValueError(f"duration must be > 0, got {duration}")
    qlim, vlim = _limits(params, position_fraction, velocity_fraction)
    knots, goals = [0.0], [rng.uniform(-qlim, qlim)]
    while knots[-1] < duration:
        move = float(rng.uniform(*MOVE_S))
        reach = vlim * move / 2  # largest |qf - q0| keeping the peak speed within vlim
        q0 = goals[-1]
        qf = rng.uniform(np.maximum(-qlim, q0 - reach), np.minimum(qlim, q0 + reach))
        moving = rng.random(q0.size) < MOVING_SHARE
        moving[int(rng.integers(q0.size))] = True
        knots.append(knots[-1] + move)
        goals.append(np.where(moving, qf, q0))
        knots.append(knots[-1] + float(rng.uniform(*DWELL_S)))
        goals.append(goals[-1])
    return RestToRest(np.array(knots), np.array(goals))


def random_fourier(params: RobotParams, duration: float, rng: np.random.Generator, *,
                   harmonics: int = 5, position_fraction: float = 0.5,
                   velocity_fraction: float = 0.5) -> Fourier:
    """Random multi-harmonic excitation, period = duration, scaled to the position / velocity limits.

    The amplitudes are drawn with a 1/k roll-off and scaled per joint so that the analytic bounds
    |q - q_c| and |qd| stay within the fractions of the limits.
    """
    if not duration > 0 or harmonics < 1:
        raise ValueError("duration must be > 0 and harmonics >= 1")
    qlim, vlim = _limits(params, position_fraction, velocity_fraction)
    k = np.arange(1, harmonics + 1)[:, None]
    dof = qlim.size
    a = rng.normal(size=(harmonics, dof)) / k
    b = rng.normal(size=(harmonics, dof)) / k
    span = rng.uniform(0.3, 1.0, dof) * qlim  # amplitude budget per joint
    q_center = rng.uniform(-(qlim - span), qlim - span)
    traj = Fourier(q_center, a, b, 1.0 / duration)
    scale = np.minimum(span / traj.amplitude_bound, vlim / traj.velocity_bound)
    return Fourier(q_center, a * scale, b * scale, 1.0 / duration)


def random_trajectory(kind: str, params: RobotParams, duration: float, rng: np.random.Generator,
                      **kwargs: Any) -> Trajectory:
    """A random trajectory of ``kind``: ``ptp`` (rest-to-rest moves with dwells), ``fourier`` or
    ``eq23`` (one paper Eq. 23 move over the whole duration)."""
    if kind == "ptp":
        return random_rest_to_rest(params, duration, rng, **kwargs)
    if kind == "eq23":
        return random_ptp(params, duration, rng, **kwargs)
    if kind == "fourier":
        return random_fourier(params, duration, rng, **kwargs)
    raise ValueError(f"unknown trajectory kind '{kind}': expected one of {', '.join(TRAJECTORY_KINDS)}")


def sample_times(duration: float, rate_hz: float) -> np.ndarray:
    """Sample times [s] k / rate for k = 0 .. round(duration * rate) - 1."""
    if not duration > 0 or not rate_hz > 0:
        raise ValueError("duration and rate_hz must be > 0")
    n = int(round(duration * rate_hz))
    if n < 2:
        raise ValueError(f"duration {duration} s at {rate_hz} Hz gives fewer than 2 samples")
    return np.arange(n) / rate_hz
