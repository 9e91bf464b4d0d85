"""Match joint states, motor currents and an optional wrench by ``header.stamp`` (bounded wait).

Policy (all stamp-based, so a replay gives the same result as the live node):
- joint states drive the output: one synchronised sample per accepted joint state;
- partners (currents, wrench) match when their stamp is within ``tolerance_ns`` of the joint state;
- a joint state waits at most ``max_wait_ns`` (measured on later joint-state stamps) for its partners;
  a stream silent for more than ``stream_timeout_ns`` is not waited for (a wrench topic that stops);
- without a matching current the joint-state effort is used (``current_source: auto``) or the sample
  is dropped (``motor_currents``); without a matching wrench the sample goes out without one;
- NaN, missing joints, duplicate and zero stamps are rejected; a stamp slightly older than the last
  one is dropped as out of order; a jump back by more than ``reset_jump_ns`` (a looping bag) resets;
  a jump ahead by more than ``reset_jump_ns`` is dropped as a wrong stamp unless ``JUMP_CONFIRM``
  joint states continue from it (a clock jump: then it resets). Resets and jumps are reported
  through ``notice`` (not throttled), each once with its reason.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from delan_ros.joint_names import joint_prefix, strip_prefix

logger = logging.getLogger(__name__)

Warn = Callable[[str], None]
CURRENT_SOURCES = ("auto", "motor_currents", "joint_states")
JUMP_CONFIRM = 3  # joint states continuing from a stamp jump ahead make it a clock jump


class InputError(ValueError):
    """One input message is unusable (NaN, missing joints, wrong length); it is skipped."""


class JointOrder:
    """Map a message's joint names onto the model's joint order (by name, cached per name tuple).

    Names may carry a tf prefix (``ur_shoulder_pan_joint``): ``tf_prefix`` when set, else a common
    prefix detected by :func:`delan_ros.joint_names.joint_prefix`; ``prefix`` is the last one found.
    """

    def __init__(self, joint_names: Sequence[str], tf_prefix: str = "") -> None:
        self.joint_names = tuple(joint_names)
        self.tf_prefix = tf_prefix
        self.prefix = ""
        self._cache: dict[tuple[str, ...], tuple[np.ndarray, str]] = {}

    def index(self, names: Sequence[str]) -> np.ndarray:
        """Indices into the message arrays giving the model's joint order; InputError if joints miss."""
        key = tuple(names)
        hit = self._cache.get(key)
        if hit is not None:
            found, self.prefix = hit
        else:
            if len(set(key)) != len(key):
                twice = sorted({n for n in key if key.count(n) > 1})
                raise InputError(f"joint names repeat {twice} (got {list(key)}): which value is "
                                 "whose is unknown")
            where = {name: i for i, name in enumerate(key)}
            prefix = ""
            if any(n not in where for n in self.joint_names):
                prefix = self.tf_prefix or joint_prefix(key, self.joint_names) or ""
                where = {name: i for i, name in enumerate(strip_prefix(key, prefix))}
            missing = [n for n in self.joint_names if n not in where]
            if missing:
                raise InputError(f"joint state lacks joints {missing} (got {list(key)}, tf_prefix "
                                 f"'{self.tf_prefix}')")
            self.prefix = prefix
            found = np.array([where[n] for n in self.joint_names], dtype=np.intp)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = (found, prefix)
        return found

    def take(self, names: Sequence[str], values: Sequence[float] | np.ndarray, what: str,
             required: bool = True) -> np.ndarray | None:
        """``values`` (one per name) reordered to the model's joints; None if empty and not required."""
        if len(values) == 0 and not required:
            return None
        if len(values) != len(names):
            raise InputError(f"{what} has {len(values)} values for {len(names)} joint names")
        out = np.asarray(values, dtype=float)[self.index(names)]
        if not np.all(np.isfinite(out)):
            if required:
                raise InputError(f"{what} contains NaN/inf: {out}")
            return None
        return out


@dataclass(frozen=True)
class SyncPolicy:
    """Matching policy; times in ns of ``header.stamp``."""

    current_source: str = "auto"
    use_wrench: bool = True
    tolerance_ns: int = 1_000_000
    max_wait_ns: int = 20_000_000
    stream_timeout_ns: int = 200_000_000
    reset_jump_ns: int = 500_000_000
    buffer: int = 512

    def __post_init__(self) -> None:
        if self.current_source not in CURRENT_SOURCES:
            raise ValueError(f"current_source must be one of {CURRENT_SOURCES}, "
                             f"got {self.current_source!r}")
        for name in ("tolerance_ns", "max_wait_ns", "stream_timeout_ns", "reset_jump_ns"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


@dataclass
class SyncedSample:
    """One synchronised sample in model joint order.

    Attributes:
        stamp_ns: joint-state header stamp [ns].
        q, qd: (6,) [rad], [rad/s].
        effort: (6,) measured effort, or None; ``effort_source`` says which topic it came from.
        wrench: (6,) environment wrench on the flange, tool0 [N, N m], or None.
        reset: True for the first sample after a reset (start, stamps went back).
    """

    stamp_ns: int
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray | None
    effort_source: str
    wrench: np.ndarray | None
    reset: bool = False


@dataclass
class SyncStats:
    """Counters of what the synchroniser accepted, emitted and dropped, by reason."""

    received: dict[str, int] = field(default_factory=lambda: {"joint_states": 0, "currents": 0,
                                                              "wrench": 0})
    emitted: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    without_wrench: int = 0
    current_fallback: int = 0
    resets: int = 0
    messages: dict[str, str] = field(default_factory=dict)  # reason -> its last message

    def drop(self, reason: str, message: str | None = None) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        if message is not None:
            self.messages[reason] = message

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


@dataclass
class _Pending:
    stamp: int
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray | None


class _Stream:
    """Buffer of one partner stream (stamp, values), oldest first."""

    def __init__(self, size: int) -> None:
        self.items: deque[tuple[int, np.ndarray]] = deque(maxlen=size)
        self.last: int | None = None

    def match(self, stamp: int, tol: int) -> tuple[int, np.ndarray] | None:
        """Pop the entry nearest to ``stamp`` within ``tol`` (and everything older)."""
        items = self.items
        while items and items[0][0] < stamp - tol:
            items.popleft()
        best = None
        for k, (s, _) in enumerate(items):
            if s > stamp + tol:
                break
            if best is None or abs(s - stamp) < abs(items[best][0] - stamp):
                best = k
        if best is None:
            return None
        for _ in range(best):
            items.popleft()
        return items.popleft()

    def alive(self, stamp: int, timeout: int) -> bool:
        return self.last is not None and self.last >= stamp - timeout

    def clear(self) -> None:
        self.items.clear()
        self.last = None

    def keep_between(self, low: int, high: int) -> None:
        """Keep only entries with stamps in [low, high] (those of a new bag loop)."""
        kept = [item for item in self.items if low <= item[0] <= high]
        self.items.clear()
        self.items.extend(kept)
        self.last = max((s for s, _ in kept), default=None)


class Synchronizer:
    """Turn the three input streams into :class:`SyncedSample` s (see the module docstring)."""

    def __init__(self, policy: SyncPolicy | None = None, warn: Warn | None = None,
                 notice: Warn | None = None) -> None:
        self.policy = policy or SyncPolicy()
        self.warn = warn or logger.warning
        self.notice = notice or self.warn  # resets and stamp jumps: once each, never throttled
        self._ahead: list[int] = []  # stamps of a jump ahead, waiting for confirmation
        self.stats = SyncStats()
        self._pending: deque[_Pending] = deque()
        self._currents = _Stream(self.policy.buffer)
        self._wrench = _Stream(self.policy.buffer)
        self._last_js: int | None = None
        self._last_released: int | None = None
        self._first_js: int | None = None
        self._reset_flag = True
        self._wrench_stopped_warned = False
        self._fallback_warned = False

    # -- inputs ---------------------------------------------------------------------------------
    def add_joint_state(self, stamp_ns: int, q: np.ndarray, qd: np.ndarray,
                        effort: np.ndarray | None = None) -> list[SyncedSample]:
        """Add a joint state (model order); returns the samples released by it."""
        self.stats.received["joint_states"] += 1
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self._reject("nan", f"joint state at {stamp_ns} ns has NaN position/velocity: skipped")
            return []
        if effort is not None and not np.all(np.isfinite(effort)):
            effort = None
        last = self._last_js
        if stamp_ns <= 0 and last is not None:
            self._reject("zero_stamp", f"joint state stamped {stamp_ns} ns after {last} ns (header."
                         "stamp not set?): skipped, not taken as a reset")
            return []
        if last is not None and stamp_ns - last > self.policy.reset_jump_ns:
            ahead = self._ahead
            if ahead and not 0 < stamp_ns - ahead[-1] <= self.policy.reset_jump_ns:
                ahead.clear()
            ahead.append(stamp_ns)
            if len(ahead) < JUMP_CONFIRM:
                self.stats.drop("stamp_jump")
                if len(ahead) == 1:
                    self.notice(f"joint-state stamp {stamp_ns} ns jumped ahead of the last ({last} ns) "
                                f"by {(stamp_ns - last) * 1e-9:.3f} s: skipped as a wrong stamp")
                return []
            ahead.clear()
            self.notice(f"joint-state stamps jumped ahead by {(stamp_ns - last) * 1e-9:.3f} s and "
                        f"continued there ({JUMP_CONFIRM} samples): clock jump, estimator reset")
            out = self.flush()
            self.reset(keep=(stamp_ns - self.policy.tolerance_ns, stamp_ns + self.policy.max_wait_ns))
            self.stats.resets += 1
            return out + self._accept_joint_state(stamp_ns, q, qd, effort)
        self._ahead.clear()
        if last is not None and stamp_ns <= last:
            if stamp_ns == last:
                self._reject("duplicate", f"duplicate joint-state stamp {stamp_ns} ns: skipped")
                return []
            if last - stamp_ns <= self.policy.reset_jump_ns:
                self._reject("out_of_order", f"joint-state stamp {stamp_ns} ns older than the last "
                             f"({last} ns): skipped")
                return []
            self.notice(f"joint-state stamps went back by {(last - stamp_ns) * 1e-9:.3f} s (from "
                        f"{last} to {stamp_ns} ns: a looping bag or a clock reset): estimator reset")
            out = self.flush()
            self.reset(keep=(stamp_ns - self.policy.tolerance_ns,
                             stamp_ns + self.policy.max_wait_ns))
            self.stats.resets += 1
            return out + self._accept_joint_state(stamp_ns, q, qd, effort)
        return self._accept_joint_state(stamp_ns, q, qd, effort)

    def _accept_joint_state(self, stamp_ns: int, q: np.ndarray, qd: np.ndarray,
                                    effort: np.ndarray | None) -> list[SyncedSample]:
        if self._first_js is None:
            self._first_js = stamp_ns
        self._last_js = stamp_ns
        self._pending.append(_Pending(stamp_ns, np.array(q, dtype=float), np.array(qd, dtype=float),
                                      None if effort is None else np.array(effort, dtype=float)))
        return self._release()

    def add_current(self, stamp_ns: int, current: np.ndarray) -> list[SyncedSample]:
        """Add a motor-current message (model order, [A])."""
        self.stats.received["currents"] += 1
        return self._add_partner(self._currents, "current", stamp_ns, current)

    def add_wrench(self, stamp_ns: int, wrench: np.ndarray) -> list[SyncedSample]:
        """Add a wrench (tool0, environment on the flange)."""
        self.stats.received["wrench"] += 1
        if not self.policy.use_wrench:
            return []
        return self._add_partner(self._wrench, "wrench", stamp_ns, wrench)

    def flush(self) -> list[SyncedSample]:
        """Release every pending joint state now (end of a replay, shutdown, inputs went quiet)."""
        return self._release(force=True)

    def reset(self, keep: tuple[int, int] | None = None) -> None:
        """Forget buffered messages (all, or all outside ``keep`` = (low, high) [ns]); the next
        sample is flagged ``reset``."""
        self._pending.clear()
        for stream in (self._currents, self._wrench):
            if keep is None:
                stream.clear()
            else:
                stream.keep_between(*keep)
        self._last_js = None
        self._last_released = None
        self._first_js = None
        self._reset_flag = True
        self._wrench_stopped_warned = False

    @property
    def pending(self) -> int:
        return len(self._pending)

    # -- internals ------------------------------------------------------------------------------
    def _reject(self, reason: str, message: str) -> None:
        self.stats.drop(reason, message)
        self.warn(message)

    def _add_partner(self, stream: _Stream, what: str, stamp_ns: int,
                     values: np.ndarray) -> list[SyncedSample]:
        values = np.array(values, dtype=float)
        if not np.all(np.isfinite(values)):
            self._reject(f"{what}_nan", f"{what} at {stamp_ns} ns has NaN: skipped")
            return []
        if stream.last is not None and (stamp_ns <= 0 or
                                        stamp_ns - stream.last > self.policy.reset_jump_ns):
            self._reject(f"{what}_stamp_jump", f"{what} stamp {stamp_ns} ns jumps from the last "
                         f"({stream.last} ns): skipped as a wrong stamp")
            return []
        if stream.last is not None and stamp_ns <= stream.last:
            if stamp_ns == stream.last:
                self._reject(f"{what}_duplicate", f"duplicate {what} stamp {stamp_ns} ns: skipped")
                return []
            if stream.last - stamp_ns <= self.policy.reset_jump_ns:
                self._reject(f"{what}_out_of_order", f"{what} stamp {stamp_ns} ns older than the "
                             f"last ({stream.last} ns): skipped")
                return []
            stream.clear()  # this stream looped; joint states will reset when they loop too
        tol = self.policy.tolerance_ns
        released = self._last_released
        if released is not None and stamp_ns < released - tol \
                and released - stamp_ns <= self.policy.reset_jump_ns:
            stream.last = stamp_ns
            self._reject(f"{what}_late", f"{what} at {stamp_ns} ns arrived after its joint state "
                         "was released: skipped")
            return []
        stream.items.append((stamp_ns, values))
        stream.last = stamp_ns
        return self._release()

    def _waits_for(self, stream: _Stream, stamp: int) -> bool:
        p = self.policy
        if stream.alive(stamp, p.stream_timeout_ns):
            return True
        # Never seen yet: wait during the start-up window only.
        return (stream.last is None and self._first_js is not None
                and stamp - self._first_js <= p.stream_timeout_ns)

    def _release(self, force: bool = False) -> list[SyncedSample]:
        out: list[SyncedSample] = []
        p = self.policy
        newest = self._last_js
        while self._pending:
            js = self._pending[0]
            expired = force or (newest is not None and newest - js.stamp > p.max_wait_ns)
            want_current = p.current_source != "joint_states" and (
                p.current_source == "motor_currents" or self._waits_for(self._currents, js.stamp))
            want_wrench = p.use_wrench and self._waits_for(self._wrench, js.stamp)
            cur_hit = self._currents.match(js.stamp, p.tolerance_ns) if want_current else None
            wr_hit = self._wrench.match(js.stamp, p.tolerance_ns) if want_wrench else None
            current = None if cur_hit is None else cur_hit[1]
            wrench = None if wr_hit is None else wr_hit[1]
            complete = (not want_current or current is not None) and \
                (not want_wrench or wrench is not None)
            if not complete and not expired:
                if cur_hit is not None:  # put back what matched; wait for the rest
                    self._currents.items.appendleft(cur_hit)
                if wr_hit is not None:
                    self._wrench.items.appendleft(wr_hit)
                break
            self._pending.popleft()
            self._last_released = js.stamp
            sample = self._make(js, current, wrench, want_wrench)
            if sample is not None:
                out.append(sample)
        return out

    def _make(self, js: _Pending, current: np.ndarray | None, wrench: np.ndarray | None,
              wanted_wrench: bool) -> SyncedSample | None:
        p = self.policy
        if current is not None:
            effort, source = current, "motor_currents"
        elif p.current_source != "motor_currents" and js.effort is not None:
            effort, source = js.effort, "joint_states"
            if p.current_source == "auto" and self._currents.last is not None:
                self.stats.current_fallback += 1
                if not self._fallback_warned:
                    self._fallback_warned = True
                    self.warn(f"no motor current matched stamp {js.stamp} ns: using the "
                              "joint-state effort (warned once)")
        else:
            self._reject("missing_current", f"no motor current for stamp {js.stamp} ns: skipped")
            return None
        if wrench is None and p.use_wrench:
            if wanted_wrench:
                self.stats.without_wrench += 1
            elif self._wrench.last is not None and not self._wrench_stopped_warned:
                self._wrench_stopped_warned = True
                self.warn(f"wrench topic silent for > {p.stream_timeout_ns * 1e-9:.3f} s: "
                          "continuing without the sensed wrench")
        if wrench is not None:
            self._wrench_stopped_warned = False
        reset, self._reset_flag = self._reset_flag, False
        self.stats.emitted += 1
        return SyncedSample(js.stamp, js.q, js.qd, effort, source, wrench, reset)
