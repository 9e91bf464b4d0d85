"""Plausibility of input messages before they reach the synchroniser (no ROS).

* Range: positions, velocities and currents beyond what the robot can do (the importer's
  ``absurd magnitude`` bounds of the robot params: |q| > limit + 0.1 rad, |qd| > 1.5 max velocity
  + 0.1 rad/s, |i| > 3 max torque / drive gain) are rejected.
* Position jump: a joint state whose positions moved further since the last accepted one than the
  joints can (1.5 max velocity x elapsed time + 0.02 rad) is rejected. A jump in the same order that
  persists (``confirm`` consecutive messages that follow each other) is taken as the new position.
* Name order, every message, on /joint_states and /motor_currents alike: values are mapped by their
  names (names are the truth; a missing or duplicated name is refused by ``JointOrder``). A message
  whose names come in another order than the last accepted one's must continue it by name: joint
  states in position and in velocity (a swap at a moment two positions coincide still changes the
  velocities), currents within ``CURRENT_STEP`` of the drive's range. If not, its values were not
  reordered with the names (a joint-name permutation): that order is refused from then on, on that
  topic. An order change that passes is reported once (``changed_order``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from delan_ros.data.importers import physical_bounds
from delan_ros.estimation.observer import all_true
from delan_ros.estimation.sync import InputError
from delan_ros.robot.params import RobotParams


ACCELERATION = 40.0  # [rad/s^2]: above what any UR joint accelerates (velocity continuity)
VELOCITY_STEP = 0.1  # [rad/s]: velocity noise allowed on top
CURRENT_STEP = (0.03, 0.3)  # a current may step by 3 % of max torque / drive gain + 0.3 A


class InputGuard:
    """Range, position-jump and name-order checks of joint states and currents (model order)."""

    def __init__(self, params: RobotParams, confirm: int = 25) -> None:
        bounds = physical_bounds(params)
        self.q_max, self.qd_max, self.i_max = bounds["q"], bounds["qd"], bounds["current"]
        self.speed = 1.5 * np.asarray(params.max_velocity, dtype=float)
        self.i_step = (CURRENT_STEP[0] * np.asarray(params.max_torque, dtype=float)
                       / np.asarray(params.drive_gain, dtype=float) + CURRENT_STEP[1])
        self.min_dt = 1.0 / float(params.rtde_rate_hz)
        self.confirm = int(confirm)
        self.refused: set[tuple[str, ...]] = set()  # joint-state name orders
        self.refused_currents: set[tuple[str, ...]] = set()
        self.changed_order: list[str] = []  # accepted order changes, one line each (to report)
        self._last_current: tuple[np.ndarray, tuple[str, ...]] | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the last sample (after a stamp reset: positions may start anywhere)."""
        self._last: tuple[int, np.ndarray, np.ndarray, tuple[str, ...]] | None = None
        self._jumps: list[tuple[int, np.ndarray]] = []

    def check_range(self, what: str, values: np.ndarray, bound: np.ndarray, unit: str) -> None:
        ok = np.abs(values) <= bound
        if not all_true(ok):
            j = int(np.flatnonzero(~ok)[0])
            raise InputError(f"{what} out of the robot's range: joint {j} {values[j]:.4g} {unit} "
                             f"(|limit| {bound[j]:.4g})")

    def check_current(self, current: np.ndarray, what: str = "motor current",
                      names: Sequence[str] | None = None) -> None:
        """InputError for currents beyond the drives' range; with ``names`` (the message's), also
        for a name order that does not continue the last accepted one (module docstring)."""
        self.check_range(what, current, self.i_max, "A")
        if names is None:
            return
        key = tuple(names)
        if key in self.refused_currents:
            raise InputError(f"{what} name order {list(key)} was refused (values not reordered "
                             "with the names)")
        last = self._last_current
        if last is not None and key != last[1]:
            step = np.abs(current - last[0])
            if np.any(step > self.i_step):
                self.refused_currents.add(key)
                j = int(np.argmax(step / self.i_step))
                raise InputError(f"{what} names arrive in another order ({list(key)}) and joint {j}'s "
                                 f"current steps by {step[j]:.3g} A against the last message: a "
                                 "joint-name permutation with values not reordered? this name order "
                                 "is refused")
            self.changed_order.append(f"{what} name order changed to {list(key)}; the values "
                                      "follow the names: accepted")
        self._last_current = (np.array(current, dtype=float), key)

    def check_joint_state(self, stamp_ns: int, names: Sequence[str], q: np.ndarray,
                          qd: np.ndarray) -> bool:
        """InputError when the joint state is implausible (see the module docstring); True when a
        persisting jump is taken as the new position (the estimator should restart)."""
        key = tuple(names)
        if key in self.refused:
            raise InputError(f"joint-name order {list(key)} was refused (values not reordered with "
                             "the names)")
        self.check_range("joint position", q, self.q_max, "rad")
        self.check_range("joint velocity", qd, self.qd_max, "rad/s")
        last = self._last
        if last is not None and key != last[3] and stamp_ns > last[0]:
            if not (self._follows(last[0], last[1], stamp_ns, q)
                    and self._velocity_follows(last[0], last[2], stamp_ns, qd)):
                self.refused.add(key)
                raise InputError(f"joint names arrive in another order ({list(key)}) and the "
                                 "positions or velocities jump against the last sample: a "
                                 "joint-name permutation with values not reordered? this name "
                                 "order is refused")
            self.changed_order.append(f"joint_states name order changed to {list(key)}; the "
                                      "values follow the names: accepted")
        if last is None or stamp_ns <= last[0]:  # first sample or stamps went back: sync decides
            self._accept(stamp_ns, q, qd, key)
            return False
        if self._follows(last[0], last[1], stamp_ns, q):
            self._accept(stamp_ns, q, qd, key)
            return False
        if self._jumps and not self._follows(*self._jumps[-1], stamp_ns, q):
            self._jumps.clear()
        self._jumps.append((stamp_ns, q.copy()))
        if len(self._jumps) >= self.confirm:
            self._accept(stamp_ns, q, qd, key)
            return True
        j = int(np.argmax(np.abs(q - last[1])))
        raise InputError(f"joint position jump: joint {j} moved {q[j] - last[1][j]:+.3f} rad in "
                         f"{(stamp_ns - last[0]) * 1e-9:.4f} s (more than the joint can)")

    def _follows(self, t0: int, q0: np.ndarray, t1: int, q1: np.ndarray) -> bool:
        dt = max((t1 - t0) * 1e-9, self.min_dt)
        return all_true(np.abs(q1 - q0) <= self.speed * dt + 0.02)

    def _velocity_follows(self, t0: int, qd0: np.ndarray, t1: int, qd1: np.ndarray) -> bool:
        dt = max((t1 - t0) * 1e-9, self.min_dt)
        return all_true(np.abs(qd1 - qd0) <= ACCELERATION * dt + VELOCITY_STEP)

    def _accept(self, stamp_ns: int, q: np.ndarray, qd: np.ndarray, key: tuple[str, ...]) -> None:
        self._last = (stamp_ns, q.copy(), np.array(qd, dtype=float), key)
        self._jumps.clear()


def position_jumps(stamps: np.ndarray, q: np.ndarray, params: RobotParams) -> np.ndarray:
    """Samples (N,) bool of a recording whose positions do not follow the last plausible sample (the
    rule of :class:`InputGuard`, e.g. messages of a joint-name permutation read by name); a jump
    that persists for ``confirm`` (25) samples is taken as the new position. Vectorised check
    first, a sequential pass only where a step jumps."""
    stamps = np.asarray(stamps, dtype=np.int64)
    q = np.asarray(q, dtype=float)
    bad = np.zeros(q.shape[0], dtype=bool)
    if q.shape[0] < 2:
        return bad
    guard = InputGuard(params)
    dt = np.maximum(np.diff(stamps) * 1e-9, guard.min_dt)
    step_jumps = np.any(np.abs(np.diff(q, axis=0)) > guard.speed * dt[:, None] + 0.02, axis=1)
    if not step_jumps.any():
        return bad
    first = int(np.flatnonzero(step_jumps)[0])
    names = ("",) * q.shape[1]  # the order is unknown here: a jump is a jump
    guard.check_joint_state(int(stamps[first]), names, q[first], np.zeros(q.shape[1]))
    for k in range(first + 1, q.shape[0]):
        try:
            guard.check_joint_state(int(stamps[k]), names, q[k], np.zeros(q.shape[1]))
        except InputError:
            bad[k] = True
    return bad
