"""Design of an identification excitation: segments, limits, keep-out and the condition number.

An excitation is a chain of rest-to-rest segments, so position, velocity and acceleration are
continuous everywhere (C2):

1. a slow ramp (paper Eq. 23 point to point, at most ``ramp_speed``) from the start pose,
2. blocks of a windowed Fourier series (:class:`WindowedFourier`: faded in and out with a quintic
   smoothstep, so each block starts and ends at rest) and of Eq. 23 point-to-point moves, joined by
   Eq. 23 moves,
3. a slow ramp back to the start pose.

Every block is the best of ``candidates`` random draws: the one that, added to what is already
planned, gives the smallest condition number of the base identification regressor
(:mod:`delan_ros.excite.regressor`); draws that leave the joint ranges, the velocity or acceleration
limits or the keep-out (table plane, base cylinder, checked with forward kinematics) are refused.
:func:`check_path` checks the finished excitation again on every sample at the robot's rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pinocchio as pin

from delan_ros.excite.regressor import ConditionTracker, base_columns, condition_number
from delan_ros.robot.model import RobotModel
from delan_ros.sim.trajectories import Fourier, PointToPoint

# Start pose: upper arm up, forearm level, tool pointing down (UR's usual "home" for identification).
DEFAULT_START = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
DEFAULT_SPAN = np.array([1.4, 0.9, 1.2, 1.4, 1.4, 1.6])  # default range half-width about the start
CHECKED_POINTS = ("elbow", "wrist_1", "wrist_2", "wrist_3", "tool0", "tcp")
DESIGN_RATE_HZ = 10.0  # samples per second of the regressor during the design
REPORT_RATE_HZ = 20.0  # samples per second of the reported condition number


@dataclass(frozen=True)
class ExciteConfig:
    """What the excitation must respect (every field goes into the summary JSON).

    Attributes:
        duration: total seconds, slow start and stop included.
        start: start (and end) pose [rad]; None: :data:`DEFAULT_START`.
        joint_ranges: allowed (lo, hi) [rad] per joint, None for a joint (or all): start +-
            :data:`DEFAULT_SPAN`; always within the robot's limits.
        velocity_fraction: share of the robot's joint speed limits used.
        acceleration: joint acceleration limit [rad/s^2] (1 or 6 values).
        ramp_speed: peak joint speed of the slow start and stop [rad/s].
        table_z: height of the table plane in the base frame [m]; clearance: distance every checked
            point (elbow, wrists, tool0, TCP) keeps above it [m].
        base_radius, base_height: the cylinder about the base axis (below base_height) the wrists,
            tool0 and the TCP stay out of [m].
        tcp_offset: the TCP in tool0 [m] (checked against the keep-out as well).
        block_s: seconds of each Fourier block; harmonics: its harmonics; fourier_period_s: period of
            its fundamental.
        candidates: random draws per block (the best-conditioned one is kept).
        seed: random seed (same seed and settings, same excitation).
    """

    duration: float = 600.0
    start: tuple[float, ...] | None = None
    joint_ranges: tuple[tuple[float, float] | None, ...] | None = None
    velocity_fraction: float = 0.5
    acceleration: tuple[float, ...] = (3.0,)
    ramp_speed: float = 0.25
    table_z: float = 0.0
    clearance: float = 0.05
    base_radius: float = 0.2
    base_height: float | None = None
    tcp_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    block_s: float = 20.0
    harmonics: int = 5
    fourier_period_s: float = 10.0
    candidates: int = 8
    seed: int = 0


@dataclass(frozen=True)
class Limits:
    """Joint ranges (6, 2) [rad], speed (6,) [rad/s] and acceleration (6,) [rad/s^2] limits in use."""

    ranges: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"joint_ranges_rad": self.ranges.tolist(), "velocity_rad_s": self.velocity.tolist(),
                "acceleration_rad_s2": self.acceleration.tolist()}


def limits_for(robot: RobotModel, config: ExciteConfig) -> tuple[Limits, np.ndarray]:
    """(limits, start pose) of ``config`` for ``robot``; ValueError on an impossible setting."""
    p = robot.params
    start = DEFAULT_START.copy() if config.start is None else np.asarray(config.start, dtype=float)
    if start.shape != (6,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start pose must be 6 finite joint angles [rad], got {config.start}")
    hard = np.stack([-p.position_limit, p.position_limit], axis=1)
    ranges = np.stack([start - DEFAULT_SPAN, start + DEFAULT_SPAN], axis=1)
    if config.joint_ranges is not None:
        if len(config.joint_ranges) != 6:
            raise ValueError("joint ranges: one entry (or None) per joint")
        for j, pair in enumerate(config.joint_ranges):
            if pair is not None:
                lo, hi = (float(x) for x in pair)
                if not lo < hi:
                    raise ValueError(f"joint range of {robot.joint_names[j]}: need lo < hi, got {pair}")
                ranges[j] = lo, hi
    ranges = np.stack([np.maximum(ranges[:, 0], hard[:, 0]), np.minimum(ranges[:, 1], hard[:, 1])], 1)
    outside = [robot.joint_names[j] for j in range(6)
               if not ranges[j, 0] <= start[j] <= ranges[j, 1]]
    if outside:
        raise ValueError(f"start pose outside the joint ranges at {', '.join(outside)}")
    if not 0 < config.velocity_fraction <= 1:
        raise ValueError(f"velocity fraction must be in (0, 1], got {config.velocity_fraction}")
    acc = np.broadcast_to(np.asarray(config.acceleration, dtype=float), (6,)).copy()
    if np.any(~(acc > 0)) or not config.ramp_speed > 0:
        raise ValueError("acceleration limits and ramp speed must be positive")
    velocity = p.max_velocity * config.velocity_fraction
    if config.ramp_speed > velocity.min():
        raise ValueError(f"ramp speed {config.ramp_speed} rad/s above the velocity limit "
                         f"{velocity.min():.3f} rad/s")
    return Limits(ranges, velocity, acc), start


# -- segments -------------------------------------------------------------------------------------
def _smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep S(x) = 10x^3 - 15x^4 + 6x^5 on [0, 1] and its first two derivatives."""
    x = np.clip(x, 0.0, 1.0)
    return (x**3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2,
            60 * x * (1 - x) * (1 - 2 * x))

SMOOTHSTEP_D1_MAX = 1.875  # max S'
SMOOTHSTEP_D2_MAX = 10 / np.sqrt(3)  # max |S''|


@dataclass(frozen=True)
class WindowedFourier:
    """q(t) = c + w(t) (f(t) - c) on [0, T]: a :class:`Fourier` series faded in over the first and
    out over the last ``ramp`` seconds (quintic smoothstep), so that it starts and ends at rest at c."""

    fourier: Fourier
    duration: float
    ramp: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (N, 6) at local times t (N,) [s] (held at c outside [0, T])."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        f, fd, fdd = self.fourier.evaluate(t)
        f = f - self.fourier.q_center
        r = self.ramp
        s1, d1, dd1 = _smoothstep(t / r)
        s2, d2, dd2 = _smoothstep((self.duration - t) / r)
        w = s1 * s2
        wd = d1 / r * s2 - s1 * d2 / r
        wdd = dd1 / r**2 * s2 - 2 * d1 * d2 / r**2 + s1 * dd2 / r**2
        w, wd, wdd = w[:, None], wd[:, None], wdd[:, None]
        return (self.fourier.q_center + w * f, wd * f + w * fd, wdd * f + 2 * wd * fd + w * fdd)

    @property
    def end(self) -> np.ndarray:
        return self.fourier.q_center


Segment = PointToPoint | WindowedFourier


@dataclass(frozen=True)
class Piece:
    """One segment of an excitation: kind (``ramp``, ``fourier``, ``ptp``) and its start time [s]."""

    kind: str
    t0: float
    segment: Segment

    @property
    def duration(self) -> float:
        return float(self.segment.duration)


@dataclass
class Excitation:
    """A chain of rest-to-rest segments; exact q, qd, qdd at any time."""

    pieces: list[Piece] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return self.pieces[-1].t0 + self.pieces[-1].duration if self.pieces else 0.0

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (N, 6) at times t (N,) [s] (held at the end pose after the end)."""
        t = np.asarray(t, dtype=float)
        q, qd, qdd = (np.empty((t.shape[0], 6)) for _ in range(3))
        starts = np.array([p.t0 for p in self.pieces])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        for i in np.unique(which):
            idx = which == i
            q[idx], qd[idx], qdd[idx] = self.pieces[i].segment.evaluate(t[idx] - self.pieces[i].t0)
        return q, qd, qdd

    def sample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """t, q, qd, qdd at ``rate_hz`` from 0 to the end, both included."""
        n = int(round(self.duration * rate_hz))
        t = np.arange(n + 1) / rate_hz
        return (t, *self.evaluate(t))


# -- keep-out -------------------------------------------------------------------------------------
def checked_points(robot: RobotModel, q: np.ndarray, tcp_offset: np.ndarray) -> np.ndarray:
    """Positions (N, 6, 3) in the base frame of :data:`CHECKED_POINTS` (joint origins 3-6, tool0, TCP)."""
    q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
    out = np.empty((q.shape[0], len(CHECKED_POINTS), 3))
    model, data, frame = robot.model, robot.data, robot.tool0_id
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[k])
        for i, joint in enumerate((3, 4, 5, 6)):
            out[k, i] = data.oMi[joint].translation
        pose = data.oMf[frame]
        out[k, 4] = pose.translation
        out[k, 5] = pose.translation + pose.rotation @ tcp_offset
    return out


def keepout_margins(robot: RobotModel, q: np.ndarray, config: ExciteConfig) -> dict[str, float]:
    """Smallest margins [m] over the samples: above the table plane (clearance included) and outside
    the base cylinder (negative: violated)."""
    pts = checked_points(robot, q, np.asarray(config.tcp_offset, dtype=float))
    height = float(pts[:, :, 2].min() - config.table_z - config.clearance)
    top = base_top(robot, config)
    wrist = pts[:, 1:, :]  # wrists, tool0, TCP
    radial = np.hypot(wrist[..., 0], wrist[..., 1]) - config.base_radius
    radial = np.where(wrist[..., 2] < top, radial, np.inf)
    return {"table_m": height, "base_cylinder_m": float(min(radial.min(), 1e9))}


def base_top(robot: RobotModel, config: ExciteConfig) -> float:
    """Top of the base keep-out cylinder [m] (default: shoulder height + 0.15 m)."""
    return float(config.base_height if config.base_height is not None else robot.params.dh_d[0] + 0.15)


def _safe(robot: RobotModel, q: np.ndarray, config: ExciteConfig) -> bool:
    m = keepout_margins(robot, q, config)
    return m["table_m"] >= 0 and m["base_cylinder_m"] >= 0


# -- drawing segments ----------------------------------------------------------------------------
def _ptp_duration(delta: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                  minimum: float) -> float:
    """Shortest Eq. 23 duration keeping 2|d|/T <= v and 2 pi |d| / T^2 <= a (at least ``minimum``)."""
    d = np.abs(delta)
    return float(max(minimum, np.max(2 * d / velocity), np.sqrt(np.max(2 * np.pi * d / acceleration))))


def ramp(q0: np.ndarray, qf: np.ndarray, limits: Limits, config: ExciteConfig,
         minimum: float = 3.0) -> PointToPoint:
    """The slow Eq. 23 move of the start and stop (peak speed <= ramp_speed, acceleration / 4)."""
    speed = np.full(6, config.ramp_speed)
    return PointToPoint(q0, qf, _ptp_duration(qf - q0, speed, limits.acceleration / 4, minimum))


def random_ptp_move(q0: np.ndarray, limits: Limits, rng: np.random.Generator) -> PointToPoint:
    """An Eq. 23 move from q0 to a random point of the ranges, 2-5 s, within the limits."""
    lo, hi = limits.ranges[:, 0], limits.ranges[:, 1]
    duration = rng.uniform(2.0, 5.0)
    reach = np.minimum(limits.velocity * duration / 2, limits.acceleration * duration**2 / (2 * np.pi))
    qf = rng.uniform(np.maximum(lo, q0 - reach), np.minimum(hi, q0 + reach))
    return PointToPoint(q0, qf, float(duration))


def random_block(limits: Limits, config: ExciteConfig, rng: np.random.Generator) -> WindowedFourier:
    """A windowed Fourier block inside the ranges whose analytic bounds respect the limits."""
    lo, hi = limits.ranges[:, 0], limits.ranges[:, 1]
    k = np.arange(1, config.harmonics + 1)[:, None]
    a = rng.normal(size=(config.harmonics, 6)) / k
    b = rng.normal(size=(config.harmonics, 6)) / k
    half = (hi - lo) / 2
    span = rng.uniform(0.4, 1.0, 6) * half
    center = rng.uniform(lo + span, hi - span)
    base_hz = 1.0 / config.fourier_period_s
    w = 2 * np.pi * base_hz * k
    amp = np.abs(a).sum(0) + np.abs(b).sum(0)  # |f - c| bound
    vel = (w * (np.abs(a) + np.abs(b))).sum(0)  # |f'| bound
    acc = (w**2 * (np.abs(a) + np.abs(b))).sum(0)  # |f''| bound
    r = min(3.0, config.block_s / 4)
    scale = np.minimum.reduce([span / amp,
                               limits.velocity / (SMOOTHSTEP_D1_MAX * amp / r + vel),
                               limits.acceleration / (SMOOTHSTEP_D2_MAX * amp / r**2
                                                      + 2 * SMOOTHSTEP_D1_MAX * vel / r + acc)])
    return WindowedFourier(Fourier(center, a * scale, b * scale, base_hz), config.block_s, r)


# -- the design -----------------------------------------------------------------------------------
@dataclass
class Design:
    """A designed excitation with what it was designed against."""

    excitation: Excitation
    limits: Limits
    start: np.ndarray
    columns: np.ndarray
    config: ExciteConfig


def _samples(segment: Segment, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = max(2, int(round(segment.duration * rate_hz)))
    return segment.evaluate(np.linspace(0.0, segment.duration, n))


def _chunk_samples(chunk: list[tuple[str, Segment]],
                   rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    parts = [_samples(seg, rate_hz) for _, seg in chunk]
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))  # type: ignore[return-value]


def _end(segment: Segment) -> np.ndarray:
    return segment.qf if isinstance(segment, PointToPoint) else segment.end


Chunk = list[tuple[str, Segment]]


def _best(draw: Callable[[], Chunk], robot: RobotModel, tracker: ConditionTracker,
          config: ExciteConfig, tries: int = 60) -> tuple[Chunk, np.ndarray] | None:
    """Of ``config.candidates`` safe draws, the one giving the smallest condition number (None:
    no safe draw in ``tries``)."""
    best: tuple[float, Chunk, np.ndarray] | None = None
    kept = 0
    for _ in range(tries):
        chunk = draw()
        q, qd, qdd = _chunk_samples(chunk, DESIGN_RATE_HZ * 2)
        if not _safe(robot, q, config):
            continue
        info = tracker.block_information(robot, q[::2], qd[::2], qdd[::2])
        cond = tracker.condition_with(info)
        if best is None or cond < best[0]:
            best = (cond, chunk, info)
        kept += 1
        if kept >= config.candidates:
            break
    return None if best is None else (best[1], best[2])


def design(robot: RobotModel, config: ExciteConfig, progress: bool = False) -> Design:
    """Plan an excitation of ``config.duration`` seconds for ``robot`` (see the module doc)."""
    limits, start = limits_for(robot, config)
    if not _safe(robot, start[None], config):
        raise ValueError("the start pose itself violates the keep-out (table plane / base cylinder)")
    rng = np.random.default_rng(config.seed)
    columns = base_columns(robot, limits.ranges, seed=config.seed)
    tracker = ConditionTracker(columns)
    pieces: list[Piece] = []
    t, here = 0.0, start

    def fourier_chunk() -> Chunk:  # an Eq. 23 move (the slow ramp first) to a Fourier block
        block = random_block(limits, config, rng)
        join = ramp(here, block.end, limits, config) if not pieces else PointToPoint(
            here, block.end, _ptp_duration(block.end - here, limits.velocity, limits.acceleration, 2.0))
        return [("ramp" if not pieces else "ptp", join), ("fourier", block)]

    def ptp_chunk(moves: int = 3) -> Chunk:  # a group of Eq. 23 moves
        chunk: Chunk = []
        q0 = here
        for _ in range(moves):
            move = random_ptp_move(q0, limits, rng)
            chunk.append(("ptp", move))
            q0 = move.qf
        return chunk

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(config.duration), desc="excite design", unit="s", leave=False)
    kinds = (fourier_chunk, ptp_chunk)
    turn = 0
    while True:
        found = None
        # The next kind, else the other, else one move to fill the end (the first is always a block).
        draws = (kinds[turn % 2], kinds[(turn + 1) % 2], lambda: ptp_chunk(1)) if pieces else kinds[:1]
        for draw in draws:
            found = _best(draw, robot, tracker, config)
            if found is None:
                continue
            chunk = found[0]
            length = sum(seg.duration for _, seg in chunk)
            home = ramp(_end(chunk[-1][1]), start, limits, config)  # the way back must stay possible
            if t + length + home.duration <= config.duration \
                    and _safe(robot, _samples(home, DESIGN_RATE_HZ * 2)[0], config):
                break
            found = None
        if found is None:
            break
        chunk, info = found
        for kind, seg in chunk:
            pieces.append(Piece(kind, t, seg))
            t += seg.duration
        tracker.add(info)
        here = _end(chunk[-1][1])
        turn += 1
        if bar is not None:
            bar.n = min(round(t), bar.total)
            bar.refresh()
    if not pieces:
        needed = sum(seg.duration for _, seg in fourier_chunk())
        raise ValueError(f"duration {config.duration:g} s too short for the slow start, one "
                         f"{config.block_s:g} s block and the slow stop (about {needed + 10:.0f} s)")
    ramp_out = ramp(here, start, limits, config)  # the slow stop takes what is left (same path:
    if config.duration - t > ramp_out.duration:  # a straight line in joint space, only slower)
        ramp_out = PointToPoint(here, start, config.duration - t)
    pieces.append(Piece("ramp", t, ramp_out))
    if bar is not None:
        bar.n = bar.total
        bar.close()
    return Design(Excitation(pieces), limits, start, columns, config)


# -- checks on the finished path -----------------------------------------------------------------
def check_path(robot: RobotModel, dsg: Design, q: np.ndarray, qd: np.ndarray,
               qdd: np.ndarray) -> dict[str, Any]:
    """Margins of a sampled path (N, 6) to every limit; ``ok`` is False if any is negative."""
    lim = dsg.limits
    pos = np.minimum(q - lim.ranges[:, 0], lim.ranges[:, 1] - q).min(0)
    vel = lim.velocity - np.abs(qd).max(0)
    acc = lim.acceleration - np.abs(qdd).max(0)
    keep = keepout_margins(robot, q, dsg.config)
    tol = 1e-9
    ok = bool(pos.min() >= -tol and vel.min() >= -tol and acc.min() >= -tol
              and keep["table_m"] >= -tol and keep["base_cylinder_m"] >= -tol)
    return {"ok": ok, "position_rad": pos.tolist(), "velocity_rad_s": vel.tolist(),
            "acceleration_rad_s2": acc.tolist(), "keepout_m": keep}


def report_condition(robot: RobotModel, dsg: Design) -> dict[str, Any]:
    """Condition numbers of the whole excitation's base regressor (at :data:`REPORT_RATE_HZ`)."""
    _, q, qd, qdd = dsg.excitation.sample(REPORT_RATE_HZ)
    scaled, raw = condition_number(robot, q, qd, qdd, dsg.columns)
    return {"condition_number": scaled, "condition_number_raw": raw,
            "base_parameters": int(len(dsg.columns)), "regressor_columns": 12 * robot.dof,
            "regressor": "Pinocchio joint torque regressor (10 per link) + viscous + Coulomb per "
                         "joint; independent columns by pivoted QR; condition number with unit-norm "
                         f"columns at {REPORT_RATE_HZ:g} Hz"}
