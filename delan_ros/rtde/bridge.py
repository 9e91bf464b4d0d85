"""Bridge core: read a UR controller with ur_rtde's RTDEReceiveInterface, emit CONTRACT samples.

``RTDEReceiveInterface`` keeps only the newest controller state, so the bridge polls it a little
faster than the controller rate and takes a sample whenever the controller ``timestamp`` changes.
A sample is read as a whole: the timestamp is read before and after the other fields and the read is
repeated if it changed in between, so fields of two controller cycles are never mixed. Missed
controller cycles are counted from the timestamp (``round(dt * f) - 1``) and reported as a
:class:`Gap`, never dropped silently. Stamps: controller time + an offset fixed at the first sample,
so that sample maps to the clock given (ROS time in the node, wall time in ``rtde-record``); after a
controller restart (timestamp going back) the offset is fixed again and the gap counted from the
wall clock. When the connection drops the bridge reconnects with exponential back-off.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from delan_ros.data import frames
from delan_ros.rtde import convert
from delan_ros.rtde.probe import ProbeResult, RtdeConnectionError, RtdeRecipeError, probe
from delan_ros.rtde.protocol import DEFAULT_PORT

log = logging.getLogger(__name__)

REQUIRED = ("timestamp", "actual_q", "actual_qd", "actual_current", "actual_TCP_pose",
            "actual_TCP_speed", "actual_TCP_force")
OPTIONAL = ("joint_temperatures", "robot_mode", "safety_mode", "ft_raw_wrench")
# RTDE name -> RTDEReceiveInterface getter
GETTERS = {
    "actual_q": "getActualQ", "actual_qd": "getActualQd", "actual_current": "getActualCurrent",
    "actual_TCP_pose": "getActualTCPPose", "actual_TCP_speed": "getActualTCPSpeed",
    "actual_TCP_force": "getActualTCPForce", "joint_temperatures": "getJointTemperatures",
    "robot_mode": "getRobotMode", "safety_mode": "getSafetyMode", "ft_raw_wrench": "getFtRawWrench",
}
VECTOR_EXTRAS = ("joint_temperatures", "ft_raw_wrench")
URSIM_CHECK_SAMPLES = 250


@dataclass
class BridgeSample:
    """One controller cycle in CONTRACT units and frames.

    Attributes:
        stamp_ns: header stamp [ns] (controller time + fixed offset).
        controller_time: RTDE ``timestamp`` [s] since controller start.
        q, qd, current: (6,) [rad], [rad/s], [A].
        wrench: (6,) environment on the flange, tool0 [N, N m].
        tcp_pose: (7,) tool0 in base [x, y, z, qx, qy, qz, qw]; tcp_twist: (6,) tool0 in base.
        extras: further RTDE vectors by their RTDE names (joint_temperatures, ft_raw_wrench).
        robot_mode, safety_mode: RTDE integers, or None when the controller lacks them.
        raw: the RTDE values as read (name -> list / number).
    """

    stamp_ns: int
    controller_time: float
    q: np.ndarray
    qd: np.ndarray
    current: np.ndarray
    wrench: np.ndarray
    tcp_pose: np.ndarray
    tcp_twist: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    robot_mode: int | None = None
    safety_mode: int | None = None
    raw: dict[str, object] = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class Gap:
    """Missed controller cycles before the sample stamped ``stamp_ns``."""

    stamp_ns: int
    lost: int
    reason: str  # "missed" (polling / network), "reconnect", "restart" (controller clock reset)


class SampleSink(Protocol):
    """Where bridge samples go (ROS publishers, a bag)."""

    def write_sample(self, sample: BridgeSample) -> None: ...

    def write_gap(self, gap: Gap) -> None: ...


@dataclass
class BridgeStats:
    """Counters of one bridge run."""

    samples: int = 0
    lost: int = 0
    gaps: int = 0
    reconnects: int = 0
    torn_reads: int = 0
    first_controller_time: float | None = None
    last_controller_time: float | None = None
    cpu_s: float = 0.0

    @property
    def loss_fraction(self) -> float:
        total = self.samples + self.lost
        return self.lost / total if total else 0.0


def _set_realtime(priority: int) -> None:
    """SCHED_FIFO for the calling thread (threads it starts inherit it); a warning if not allowed."""
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        log.info("bridge thread runs SCHED_FIFO priority %d", priority)
    except (PermissionError, OSError, AttributeError) as error:
        log.warning("cannot set real-time priority %d (%s): running at normal priority", priority,
                    error)


def _optional_int(value: object) -> int | None:
    return None if value is None else int(value)  # type: ignore[call-overload]


def _interface_factory() -> Callable[..., object]:
    try:
        import rtde_receive
    except ImportError as error:  # pragma: no cover - ur_rtde is a dependency
        raise RtdeConnectionError("the ur_rtde package (rtde_receive) is not installed") from error
    return rtde_receive.RTDEReceiveInterface


class RtdeBridge:
    """Connect to a controller and turn its RTDE stream into :class:`BridgeSample` objects.

    Args:
        host: controller address (the RTDE port is 30004: ur_rtde cannot use another).
        frequency: RTDE frequency [Hz] (None: 500 on e-Series, 125 on CB3).
        tcp_offset: TCP in tool0 as a UR pose (None: the controller's TCP is tool0).
        clock_ns: clock the first sample is mapped to [ns] (ROS time in the node).
        connect_timeout: limit for the pre-flight handshake [s].
        backoff: (first, max) reconnect delays [s]; doubled after every failed attempt.
        stall_timeout: no new sample for this long counts as a dropped connection [s].
        robot: robot model (name or params YAML) for the TCP-offset check at the first sample:
            a warning when actual_TCP_pose is not the tool0 of forward kinematics (None: no check).
        rt_priority: > 0: the thread calling :meth:`connect` (and ur_rtde's receive thread, which
            inherits it) runs SCHED_FIFO at this priority, as on a robot PC (needs the privilege).
    """

    def __init__(self, host: str, frequency: float | None = None, *,
                 tcp_offset: np.ndarray | None = None, clock_ns: Callable[[], int] = time.time_ns,
                 connect_timeout: float = 3.0, backoff: tuple[float, float] = (0.1, 5.0),
                 stall_timeout: float = 0.5, port: int = DEFAULT_PORT,
                 robot: str | None = None, rt_priority: int = 0) -> None:
        if frequency is not None and not 0 < frequency <= 500:
            raise ValueError(f"RTDE frequency must be in (0, 500] Hz, got {frequency}")
        self.host = host
        self.port = port
        self.requested_frequency = frequency
        self.frequency = frequency or 500.0
        self.tcp_offset = None if tcp_offset is None else np.asarray(tcp_offset, float).reshape(6)
        self.clock_ns = clock_ns
        self.connect_timeout = connect_timeout
        self.backoff = backoff
        self.stall_timeout = stall_timeout
        self.stats = BridgeStats()
        self.variables: list[str] = list(REQUIRED)
        self.version: tuple[int, int, int, int] | None = None
        self._iface: object | None = None
        self._getters: list[tuple[str, Callable[[], object]]] = []
        self._offset_ns: int | None = None
        self._last_ts: float | None = None
        self._last_stamp = -1
        self._last_wall = 0.0
        self._pending_reason = "missed"
        self._ursim_checked = False
        self._zero_currents = 0
        self._unlogged = (0, 0)
        self._last_gap_log = -1e9
        self.robot = robot
        self.rt_priority = int(rt_priority)
        self.tcp_warning: str | None = None
        self._model = None
        if robot is not None:
            from delan_ros.robot import load_robot

            self._model = load_robot(robot)  # before streaming: building it takes a while

    @property
    def stamp_offset_ns(self) -> int | None:
        """header stamp - controller time [ns] (fixed at the first sample; None before it)."""
        return self._offset_ns

    # -- connection -----------------------------------------------------------------------------
    def _probe(self) -> ProbeResult:
        wanted = list(REQUIRED) + list(OPTIONAL)
        # without a requested frequency probe at 125 Hz, which every controller series accepts
        result = probe(self.host, wanted, self.requested_frequency or 125.0, port=self.port,
                       timeout=self.connect_timeout, stream_check=True)
        missing_required = [n for n in result.missing if n in REQUIRED]
        if missing_required:
            version = ".".join(map(str, result.version))
            raise RtdeRecipeError(f"controller {self.host} (URControl {version}) refused the recipe:"
                                  f" unknown outputs {', '.join(missing_required)}")
        if result.recipe_id == 0 and not result.missing:
            series = "e-Series: at most 500 Hz" if result.e_series else "CB3: at most 125 Hz"
            raise RtdeRecipeError(f"controller {self.host} (URControl "
                                  f"{'.'.join(map(str, result.version))}, {series}) refused the "
                                  f"output recipe at {self.requested_frequency or 125.0:g} Hz")
        return result

    def connect(self) -> None:
        """Pre-flight handshake, then the RTDEReceiveInterface (raises within seconds on failure).

        Raises:
            RtdeConnectionError: host unreachable / refusing / not RTDE.
            RtdeRecipeError: the controller lacks a required output.
        """
        result = self._probe()
        self.version = result.version
        if self.requested_frequency is None:
            self.frequency = 500.0 if result.e_series else 125.0
        if not result.e_series and self.frequency > 125.0:
            raise RtdeRecipeError(f"controller {self.host} is a CB3 (version "
                                  f"{result.version[0]}.{result.version[1]}): at most 125 Hz, "
                                  f"not {self.frequency:g}")
        skipped = [n for n in OPTIONAL if n in result.missing]
        if skipped:
            log.info("controller %s lacks %s: not published", self.host, ", ".join(skipped))
        self.variables = list(REQUIRED) + [n for n in OPTIONAL if n not in result.missing]
        if self.rt_priority > 0:
            _set_realtime(self.rt_priority)
        factory = _interface_factory()
        try:
            self._iface = factory(self.host, self.frequency, self.variables)
        except RuntimeError as error:
            raise RtdeConnectionError(f"ur_rtde could not connect to {self.host}: {error}") from None
        self._bind_getters()
        log.info("connected to %s (URControl %s) at %.0f Hz: %s", self.host,
                 ".".join(map(str, result.version)), self.frequency, ", ".join(self.variables))

    def _bind_getters(self) -> None:
        iface = self._iface
        self._get_ts = iface.getTimestamp  # type: ignore[attr-defined]
        self._connected = iface.isConnected  # type: ignore[attr-defined]
        self._getters = [(n, getattr(iface, GETTERS[n])) for n in self.variables if n in GETTERS]

    def _reconnect(self, stop: threading.Event, deadline: float | None) -> bool:
        """Reconnect with exponential back-off until success, ``stop`` or ``deadline``."""
        delay = self.backoff[0]
        attempt = 0
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            attempt += 1
            try:
                self._probe()
                ok = self._reopen()
            except (RtdeConnectionError, RuntimeError) as error:
                log.warning("reconnect %d to %s failed: %s (retry in %.1f s)", attempt, self.host,
                            error, delay)
                ok = False
            if ok:
                self._bind_getters()
                self.stats.reconnects += 1
                self._pending_reason = "reconnect"
                log.warning("reconnected to %s after %d attempt(s)", self.host, attempt)
                return True
            stop.wait(delay)
            delay = min(delay * 2.0, self.backoff[1])
        return False

    def _reopen(self) -> bool:
        """Open the stream again on the same RTDEReceiveInterface (or a new one, see below)."""
        iface = self._iface
        if iface.isConnected():  # type: ignore[union-attr]
            iface.disconnect()  # a stalled stream: stop its receive thread first
        if self.requested_frequency not in (None, 500.0 if self.version and self.version[0] >= 5
                                            else 125.0):
            # ur_rtde's reconnect() falls back to the default frequency: rebuild at the requested one
            self._iface = _interface_factory()(self.host, self.frequency, self.variables)
            return bool(self._iface.isConnected())  # type: ignore[attr-defined]
        return bool(iface.reconnect())  # type: ignore[union-attr]

    def close(self) -> None:
        """Disconnect from the controller."""
        iface, self._iface = self._iface, None
        if iface is not None:
            try:
                iface.disconnect()  # type: ignore[attr-defined]
            except RuntimeError:
                pass

    # -- samples --------------------------------------------------------------------------------
    def _read(self) -> tuple[float, dict[str, object]] | None:
        """(timestamp, values) of one controller cycle, or None when the state changed 3 times."""
        for _ in range(3):
            ts = self._get_ts()
            values = {name: get() for name, get in self._getters}
            if self._get_ts() == ts:
                return ts, values
            self.stats.torn_reads += 1
        return None

    def _stamp(self, ts: float) -> tuple[int, Gap | None]:
        """Header stamp of controller time ``ts`` and the gap before it (if any)."""
        now_wall = time.monotonic()
        gap = None
        period = 1.0 / self.frequency
        if self._offset_ns is None:
            self._offset_ns = int(self.clock_ns()) - int(round(ts * 1e9))
        elif ts < self._last_ts:  # type: ignore[operator]
            # controller restarted: its clock began again; map the new epoch to the given clock
            self._offset_ns = max(int(self.clock_ns()), self._last_stamp + 1) - int(round(ts * 1e9))
            lost = max(0, int(round((now_wall - self._last_wall) / period)) - 1)
            gap = Gap(self._offset_ns + int(round(ts * 1e9)), lost, "restart")
        else:
            steps = int(round((ts - self._last_ts) / period))  # type: ignore[operator]
            if steps > 1:
                gap = Gap(self._offset_ns + int(round(ts * 1e9)), steps - 1, self._pending_reason)
        self._pending_reason = "missed"
        self._last_wall = now_wall
        return self._offset_ns + int(round(ts * 1e9)), gap

    def _log_gap(self, ts: float, gap: Gap) -> None:
        """Log every gap, at most one line per second (the counts stay exact in ``stats``)."""
        self._unlogged = (self._unlogged[0] + 1, self._unlogged[1] + gap.lost)
        now = time.monotonic()
        if gap.reason != "missed" or now - self._last_gap_log >= 1.0:
            gaps, lost = self._unlogged
            log.warning("RTDE gap before t=%.3f s (%s): %d sample(s) lost%s; %d lost in all",
                        ts, gap.reason, gap.lost,
                        f" ({gaps} gaps, {lost} samples since the last report)" if gaps > 1 else "",
                        self.stats.lost)
            self._unlogged = (0, 0)
            self._last_gap_log = now

    def _make_sample(self, ts: float, values: dict[str, object], stamp: int) -> BridgeSample:
        pose6 = np.asarray(values["actual_TCP_pose"], dtype=float)
        off = self.tcp_offset
        extras = {n: np.asarray(values[n], dtype=float) for n in VECTOR_EXTRAS if n in values}
        return BridgeSample(
            stamp_ns=stamp, controller_time=ts,
            q=np.asarray(values["actual_q"], dtype=float),
            qd=np.asarray(values["actual_qd"], dtype=float),
            current=np.asarray(values["actual_current"], dtype=float),
            wrench=convert.tool0_wrench(values["actual_TCP_force"], pose6, off)[0],
            tcp_pose=convert.tool0_pose(pose6, off)[0],
            tcp_twist=convert.tool0_twist(values["actual_TCP_speed"], pose6, off)[0],
            extras=extras,
            robot_mode=_optional_int(values.get("robot_mode")),
            safety_mode=_optional_int(values.get("safety_mode")),
            raw=values)

    def _check_tcp(self, sample: BridgeSample) -> None:
        """Warn when the TCP pose is not tool0 of the robot's forward kinematics (TCP offset)."""
        model = self._model
        if model is None:
            return
        flange = model.fk(sample.q)
        pose6 = np.asarray(sample.raw["actual_TCP_pose"], dtype=float)
        estimate = frames.estimate_tcp_offset(flange.position, flange.rotation, pose6[:3],
                                              frames.rotvec_to_matrix(pose6[3:]))
        configured = np.zeros(6) if self.tcp_offset is None else self.tcp_offset
        if (np.linalg.norm(estimate[:3] - configured[:3]) > 0.01
                or np.linalg.norm(estimate[3:] - configured[3:]) > 0.02):
            self.tcp_warning = (
                f"actual_TCP_pose is {np.linalg.norm(estimate[:3]):.3f} m / "
                f"{np.linalg.norm(estimate[3:]):.3f} rad from tool0 of the {model.name} model: the "
                f"controller has a TCP offset (about {(np.round(estimate, 4) + 0.0).tolist()}) that "
                f"tcp_offset ({configured.tolist()}) does not match, so /tcp_pose, /tcp_twist and the "
                f"wrench's moment are off (or the robot is not a {model.name})")
            log.warning(self.tcp_warning)

    def _check_ursim(self, sample: BridgeSample) -> None:
        if not np.any(sample.current):
            self._zero_currents += 1
        if self.stats.samples >= URSIM_CHECK_SAMPLES:
            self._ursim_checked = True
            if self._zero_currents == self.stats.samples:
                log.warning("controller %s reports all motor currents as exactly zero for %d samples:"
                            " it looks like URSim (the simulator has no motor currents); the "
                            "current-based estimators need a real robot", self.host,
                            self.stats.samples)

    def run(self, sink: SampleSink, *, duration: float | None = None,
            stop: threading.Event | None = None, max_samples: int | None = None) -> BridgeStats:
        """Stream into ``sink`` until ``duration`` [s], ``max_samples``, or ``stop`` is set.

        Connects first if needed. A dropped connection is re-established with back-off (counted in
        ``stats.reconnects``); the cycles missed meanwhile are reported as a :class:`Gap`.
        """
        stop = stop or threading.Event()
        if self._iface is None:
            self.connect()
        start = time.monotonic()
        deadline = None if duration is None else start + duration
        cpu0 = time.process_time()
        period = 1.0 / self.frequency
        last_new = time.monotonic()
        try:
            while not stop.is_set():
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    break
                if max_samples is not None and self.stats.samples >= max_samples:
                    break
                ts = self._get_ts()
                if self._last_ts is not None and ts == self._last_ts:
                    if now - last_new > self.stall_timeout or not self._connected():
                        log.warning("RTDE stream from %s stopped (%s); reconnecting", self.host,
                                    "disconnected" if not self._connected() else
                                    f"no data for {now - last_new:.2f} s")
                        if not self._reconnect(stop, deadline):
                            break
                        last_new = time.monotonic()
                        continue
                    # wait for the next controller cycle: sleep most of the period, then poll
                    wait = period * 0.05 if now - last_new > 0.5 * period else period * 0.25
                    time.sleep(wait)
                    continue
                read = self._read()
                if read is None:
                    continue
                ts, values = read
                stamp, gap = self._stamp(ts)
                if gap is not None:
                    self.stats.gaps += 1
                    self.stats.lost += gap.lost
                    self._log_gap(ts, gap)
                    sink.write_gap(gap)
                self._last_ts = ts
                self._last_stamp = stamp
                last_new = time.monotonic()
                sample = self._make_sample(ts, values, stamp)
                sink.write_sample(sample)
                self.stats.samples += 1
                if self.stats.first_controller_time is None:
                    self.stats.first_controller_time = ts
                self.stats.last_controller_time = ts
                if not self._ursim_checked:
                    if self.stats.samples == 1:
                        self._check_tcp(sample)
                    self._check_ursim(sample)
        finally:
            self.stats.cpu_s += time.process_time() - cpu0
        return self.stats
