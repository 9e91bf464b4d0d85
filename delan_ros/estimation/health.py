"""What the estimator's ``/diagnostics`` says, decided without ROS: the core's own state
(:class:`CoreStatus`) and the inputs refused since the last report, turned into one :class:`Health`
(level, message, values) that the node copies into a ``diagnostic_msgs/DiagnosticStatus``.

Levels: ``error`` while the estimator has no trustworthy output (a non-finite state not yet
recovered, an unusable model, every input of the period refused); ``warn`` while something is
refused, was recovered from in the period, or looks wrong (efforts of the other kind, mislabelled
currents, the bare nominal model); ``ok`` otherwise. The message always gives counts and reasons.
"""

from __future__ import annotations

import re
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Callable, Iterator, Mapping

from delan_ros.estimation.observer import CollisionEvent

LEVELS = ("ok", "warn", "error")


@dataclass(frozen=True)
class CoreStatus:
    """The estimator core's own health (``EstimatorCore.status()``).

    Attributes:
        samples: samples processed into outputs.
        faults: non-finite events so far (each reset the filter, observer and detector).
        fault: while a fault lasts (no finite output since it), its reason; else None.
        last_fault: reason of the last fault (kept after recovery).
        refused: samples the core refused (non-finite input) so far.
        warnings: standing warnings (efforts of the other kind, mislabelled currents, no model).
        payload_mass: the payload in use [kg].
        collision: a collision event is open.
        collision_detection: ``on``, ``off`` (no identified model) or ``paused: ...``.
        collision_thresholds: where the thresholds come from (calibrated / static).
        wrench_jacobian, wrench_std_source: where the wrench's Jacobian and its std come from.
        wrench_std, wrench_bias: the last per-axis std and the zeroed bias (6-D wrench) [N, N m].
        last_event: the last collision event (onset, peak, joints), None before the first.
    """

    samples: int = 0
    faults: int = 0
    fault: str | None = None
    last_fault: str | None = None
    refused: int = 0
    warnings: tuple[str, ...] = ()
    payload_mass: float = 0.0
    collision: bool = False
    collision_detection: str = "on"
    collision_thresholds: str = ""
    wrench_jacobian: str = ""
    wrench_std_source: str = ""
    wrench_std: tuple[float, ...] = ()
    wrench_bias: tuple[float, ...] = ()
    last_event: CollisionEvent | None = None


@dataclass(frozen=True)
class Health:
    """One diagnostics verdict: ``level`` in LEVELS, a one-line ``message``, key / value strings."""

    level: str
    message: str
    values: dict[str, str] = field(default_factory=dict)


class HealthMonitor:
    """Counts refused inputs by reason and judges each report period (see the module docstring)."""

    def __init__(self, fatal: str | None = None) -> None:
        self.refused: Counter[str] = Counter()  # reason key -> count, since start
        self.reasons: dict[str, str] = {}  # reason key -> the last message of that kind
        self._seen: Counter[str] = Counter()  # counts at the last report
        self._faults_seen = 0
        self._in_fault = False  # the last report was in a fault
        self._samples_seen = 0
        self.fatal = fatal  # nothing can be estimated (unusable model): its reason

    def refuse(self, key: str, message: str) -> None:
        """One input refused for reason ``key`` (e.g. ``joint_states``), ``message`` says why."""
        self.refused[key] += 1
        self.reasons[key] = message

    def report(self, core: CoreStatus, dropped: Mapping[str, int] | None = None,
               drop_reasons: Mapping[str, str] | None = None) -> Health:
        """The verdict on the period since the last call. ``dropped``: cumulative counts of other
        refusals (the synchroniser's) by reason, ``drop_reasons`` their last messages."""
        totals = Counter(self.refused)
        totals.update(dropped or {})
        reasons = dict(drop_reasons or {}, **self.reasons)
        window = {k: n - self._seen.get(k, 0) for k, n in totals.items() if n > self._seen.get(k, 0)}
        faults = core.faults - self._faults_seen
        produced = core.samples - self._samples_seen
        self._seen, self._faults_seen, self._samples_seen = totals, core.faults, core.samples
        refused_text = "; ".join(f"{n} refused ({k}: {reasons.get(k, k)})"
                                 for k, n in sorted(window.items(), key=lambda kv: -kv[1]))
        errors, warnings = [], []
        if self.fatal:
            errors.append(self.fatal)
        if core.fault:
            errors.append(f"non-finite estimator state ({core.fault}): reset, no output until "
                          "the values are finite again")
        if window and produced == 0:
            errors.append(f"every input refused, no output: {refused_text}")
        elif window:
            warnings.append(f"inputs refused: {refused_text}")
        if (faults or self._in_fault) and not core.fault:
            warnings.append(f"recovered from non-finite state(s) ({core.faults} so far, last: "
                            f"{core.last_fault})")
        self._in_fault = core.fault is not None
        warnings += list(core.warnings)
        level = "error" if errors else "warn" if warnings else "ok"
        values = {"refused": str(sum(totals.values())), "refused_in_period": str(sum(window.values())),
                  "refused_by_reason": str(dict(totals)), "faults": str(core.faults),
                  "last_fault": core.last_fault or "", "outputs_in_period": str(produced)}
        return Health(level, "; ".join(errors + warnings) or "running", values)


class WarningLog:
    """The estimator's recent warnings (the last ``keep``) and their throttling: ``warn`` passes a
    message on to ``emit`` at most once per ``period_s`` for each kind (numbers ignored),
    ``notice`` every time."""

    def __init__(self, emit: Callable[[str], None], period_s: float = 2.0, keep: int = 200,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.emit = emit
        self.period_s = float(period_s)
        self.clock = clock
        self.recent: deque[str] = deque(maxlen=keep)
        self.last_emitted: dict[str, float] = {}  # kind (numbers as #) -> clock when emitted

    def __iter__(self) -> Iterator[str]:
        return iter(self.recent)

    def warn(self, message: str) -> None:
        """Keep the message; emit it unless one of its kind was emitted within ``period_s``."""
        self.recent.append(message)
        kind = re.sub(r"[-0-9.e]+", "#", message)
        now = self.clock()
        if now - self.last_emitted.get(kind, -1e9) >= self.period_s:
            self.last_emitted[kind] = now
            self.emit(message)

    def keep(self, message: str) -> None:
        """Keep the message without emitting it (the caller logs it at its own level)."""
        self.recent.append(message)

    def notice(self, message: str) -> None:
        """Keep and emit the message (resets, gate changes: each once, with its reason)."""
        self.recent.append(message)
        self.emit(message)
