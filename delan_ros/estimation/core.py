"""The estimator core shared by the ``estimator`` node and ``delan replay`` (no ROS).

Per synchronised sample: causal qdd -> model prediction (+ runtime payload / gravity) -> predicted
current, sensorless external torque, momentum-observer residual, collision flag, and J^T F when a
wrench was sensed. Sign convention (models/inference.py): external torque is the torque the
environment exerts on the joints, tau_ext = (model torque without the external term) - drive_gain * i
= J^T F, the same sign as the observer residual and as J^T F from a force sensor.

One module (about 520 lines) on purpose: the per-sample path (``process``) and the batch path
(``process_batch``) must stay one computation (replay reproduces the node sample by sample), and
both read the same state of :class:`EstimatorCore`. Its configuration (:class:`EstimatorConfig`,
``load_estimator_params``) is the seam to split along when the module grows.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import yaml

from delan_ros.estimation.acceleration import CausalAcceleration
from delan_ros.estimation.adjust import ModelAdjustment
from delan_ros.estimation.health import CoreStatus
from delan_ros.estimation.labels import LabelCheck
from delan_ros.estimation.limits import RANGES, range_errors, six
from delan_ros.estimation.contact_test import ContactTest, spread_of
from delan_ros.estimation.model_choice import collision_enabled, model_kind, no_model_warning
from delan_ros.estimation.observer import CollisionDetector, CollisionEvent, MomentumObserver, all_finite
from delan_ros.estimation.sync import SyncedSample, SyncPolicy
from delan_ros.estimation.uncertainty import STATISTICS
from delan_ros.estimation.wrench import WrenchConfig, WrenchEstimator, cached_jacobian, observable, tool_jacobian
from delan_ros.models.inference import DynamicsModel, NominalModel, Prediction
from delan_ros.models.motor import motor_acceleration
from delan_ros.robot.model import Placement, RobotModel, load_robot
from delan_ros.robot.params import RobotParams

logger = logging.getLogger(__name__)

EFFORT_KINDS = ("current", "torque")
RUNTIME = frozenset({"payload_mass", "payload_com", "gravity", "threshold_static",
                     "threshold_velocity", "threshold_acceleration", "observer_gain", "effort_is",
                     "release_ratio", "release_s"})  # what reconfigure changes without a restart
PER_JOINT = frozenset({"observer_gain", "threshold_static", "threshold_velocity",
                       "threshold_acceleration"})  # one value per joint of the robot (or one for all)
Warn = Callable[[str], None]


@dataclass(frozen=True)
class EstimatorConfig:
    """Every tunable of the estimator (the ROS parameters of params/estimator.yaml, same names)."""

    effort_is: str = "current"
    current_source: str = "auto"
    use_wrench: bool = True
    rate_hz: float = 0.0  # 0: the robot's RTDE rate
    accel_cutoff_hz: float = 25.0
    observer_gain: tuple[float, ...] = (100.0,) * 6
    threshold_static: tuple[float, ...] = (30.0, 30.0, 25.0, 8.0, 8.0, 8.0)
    threshold_velocity: tuple[float, ...] = (10.0, 10.0, 8.0, 2.0, 2.0, 2.0)
    threshold_acceleration: tuple[float, ...] = (40.0, 60.0, 20.0, 2.0, 2.0, 2.0)
    release_ratio: float = 0.5
    release_s: float = 0.05
    false_alarms_per_hour: float = 0.1  # with a calibrated model (delan calibrate): the one knob
    contact_statistic: str = "force"  # force: chi-square on the tool0 force; joint: per-joint z; chi2: over the joints
    wrench_gate: bool = True  # with a calibrated model: wrench 0 while no contact is detected
    wrench_max_std: float = 25.0  # [N, N m] directions known worse are unobservable: left out
    max_gap_s: float = 0.1
    gravity: tuple[float, ...] = (0.0, 0.0, -9.81)
    payload_mass: float = 0.0
    payload_com: tuple[float, ...] = (0.0, 0.0, 0.0)
    effort_check_samples: int = 250
    collision_without_model: bool = False  # detection with the bare nominal model (model_choice)
    latency_samples: int = 1  # 1: publish one sample late, with the motor models' rotor term
    wrench_mode: str = "wrench"  # sensorless tool wrench: "wrench" or "force" (moments zero)
    wrench_source: str = "residual"  # joint torque it is solved from: residual / external_torque
    wrench_damping: float = 0.05  # damped least squares near singularities (lam_max)
    wrench_moment_test: float = 11.34  # wrench mode: moments under this chi-square(3): a contact point's; 0: off
    wrench_lever_arm: float = 0.0  # [m] contacts within about this of tool0 (moment prior); 0: point force
    sync: SyncPolicy = field(default_factory=SyncPolicy)

    def __post_init__(self) -> None:
        """The one place the values are checked (ranges: estimation/limits.py): a ValueError names
        every bad field."""
        bad: list[str] = []
        if self.effort_is not in EFFORT_KINDS:
            bad.append(f"effort_is must be 'current' or 'torque', got {self.effort_is!r}")
        for name in [n for n in RANGES if n in self.__dataclass_fields__]:
            value = getattr(self, name)
            reason = RANGES[name].error(name, value)
            if reason:
                bad.append(reason)
            elif RANGES[name].size:
                object.__setattr__(self, name, tuple(float(x) for x in RANGES[name].values(value)))
        if self.contact_statistic not in STATISTICS:
            bad.append(f"contact_statistic must be one of {STATISTICS}, got {self.contact_statistic!r}")
        if self.latency_samples not in (0, 1) or isinstance(self.latency_samples, bool):
            bad.append(f"latency_samples must be 0 or 1, got {self.latency_samples!r}")
        try:
            self.wrench_config()
        except (TypeError, ValueError) as error:
            bad.append(str(error))
        if bad:
            raise ValueError("; ".join(bad))

    def wrench_config(self) -> WrenchConfig:
        """The wrench estimator's settings (ValueError when they are not valid)."""
        return WrenchConfig(mode=self.wrench_mode, source=self.wrench_source,
                            damping=float(self.wrench_damping),
                            moment_test=float(self.wrench_moment_test),
                            max_std=float(self.wrench_max_std),
                            lever_arm=float(self.wrench_lever_arm))

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "EstimatorConfig":
        """Build from a flat dict of ROS parameter values (unknown keys are ignored)."""
        names = set(cls.__dataclass_fields__) - {"sync"}
        kwargs: dict[str, Any] = {k: params[k] for k in names if k in params}
        sync_keys = ("sync_tolerance_s", "sync_max_wait_s", "stream_timeout_s", "reset_jump_s")
        bad = range_errors({k: params[k] for k in sync_keys if k in params})
        if bad:
            raise ValueError("; ".join(bad))
        sync = {}
        for key, attr in (("sync_tolerance_s", "tolerance_ns"), ("sync_max_wait_s", "max_wait_ns"),
                          ("stream_timeout_s", "stream_timeout_ns"),
                          ("reset_jump_s", "reset_jump_ns")):
            if key in params:
                sync[attr] = int(round(float(params[key]) * 1e9))
        for key in ("current_source", "use_wrench"):
            if key in params:
                sync[key] = params[key]
        return cls(**kwargs, sync=SyncPolicy(**sync))


def load_estimator_params(path: str | Path | None = None, node: str = "estimator") -> dict[str, Any]:
    """The ``ros__parameters`` of ``node`` in a ROS params file (default params/estimator.yaml)."""
    if path is None:
        from delan_ros.resources import params_path

        path = params_path("estimator")
    raw = yaml.safe_load(Path(path).read_text()) or {}
    for key in (node, f"/{node}", "/**"):
        section = raw.get(key)
        if isinstance(section, dict) and "ros__parameters" in section:
            return dict(section["ros__parameters"])
    raise ValueError(f"{path}: no '{node}: ros__parameters:' section")


@dataclass
class EstimatorOutput:
    """Outputs for one sample (model joint order)."""

    stamp_ns: int
    predicted_current: np.ndarray  # (6,) [A]
    external_torque: np.ndarray  # (6,) [N m], sensorless
    residual: np.ndarray  # (6,) [N m], momentum observer
    collision: bool
    measured_current: np.ndarray  # (6,) [A]
    qdd: np.ndarray  # (6,) [rad/s^2], causal estimate
    sensor_torque: np.ndarray | None  # (6,) J^T F [N m] when a wrench was sensed
    wrench: np.ndarray | None = None  # (6,) sensorless tool wrench, tool0 [N, N m]
    wrench_std: np.ndarray | None = None  # (6,) its per-axis standard deviation
    residual_sigma: np.ndarray | None = None  # (6,) contact-free residual spread here [N m]


@dataclass
class BatchOutput:
    """Outputs for N samples; ``sensor_torque`` (J^T F) is None when no wrench was given."""

    stamps: np.ndarray
    predicted_current: np.ndarray
    external_torque: np.ndarray
    residual: np.ndarray
    collision: np.ndarray
    measured_current: np.ndarray
    qdd: np.ndarray
    sensor_torque: np.ndarray | None
    events: list[CollisionEvent]
    wrench: np.ndarray | None = None  # (N, 6) sensorless tool wrench, tool0
    wrench_std: np.ndarray | None = None
    residual_sigma: np.ndarray | None = None  # (N, 6) contact-free residual spread [N m]


@dataclass(frozen=True)
class Reconfigured:
    """The answer of :meth:`EstimatorCore.reconfigure`: accepted (then ``config`` is the new one)
    or refused with the reason (every bad name or value)."""

    accepted: bool
    reason: str = ""
    config: EstimatorConfig | None = None


def make_model(model: str | Path | DynamicsModel | None,
               robot: RobotParams | str | Path | None = "ur10e") -> DynamicsModel:
    """A model object: a loaded file (checked against ``robot`` unless None), the nominal model
    (``None``/``""``/``"nominal"``, of ``robot``, default ur10e) or the object as given."""
    if model is None or (isinstance(model, str) and model in ("", "nominal")):
        return NominalModel(load_robot(robot or "ur10e"))
    if isinstance(model, (str, Path)):
        from delan_ros.models.inference import load_model

        return load_model(model, robot=robot if robot is None or isinstance(robot, RobotParams)
                          else str(robot))
    return model


def _check_ranges(**values: Any) -> None:
    bad = range_errors(values)
    if bad:
        raise ValueError("; ".join(bad))


class EstimatorCore:
    """Stateful estimator: ``process`` one sample (online) or ``process_batch`` (replay), same math."""

    def __init__(self, model: DynamicsModel, config: EstimatorConfig | None = None,
                 warn: Warn | None = None, robot: RobotModel | None = None) -> None:
        self.config = config or EstimatorConfig()
        self.warn = warn or logger.warning
        self.model = model
        self.robot = robot or getattr(model, "robot_model", None) or load_robot(model.robot)
        if tuple(model.joint_names) != tuple(self.robot.joint_names):
            raise ValueError(f"model joints {list(model.joint_names)} differ from the robot's "
                             f"{list(self.robot.joint_names)}")
        self.joint_names = tuple(model.joint_names)
        self.dof = len(self.joint_names)  # every joint-space size comes from the robot
        self.drive_gain = np.asarray(model.drive_gain, dtype=float).reshape(self.dof)
        cfg = self.config
        rate = cfg.rate_hz or float(self.robot.params.rtde_rate_hz)
        self.nominal_dt = 1.0 / rate
        self.accel = CausalAcceleration(rate, cfg.accel_cutoff_hz, self.dof)
        self.observer = MomentumObserver(self.per_joint(cfg.observer_gain, "observer_gain"))
        self.detector = CollisionDetector(self.per_joint(cfg.threshold_static, "threshold_static"),
                                          self.per_joint(cfg.threshold_velocity, "threshold_velocity"),
                                          cfg.release_ratio, cfg.release_s,
                                          self.per_joint(cfg.threshold_acceleration,
                                                         "threshold_acceleration"))
        self.adjust = ModelAdjustment(self.robot)
        spread = spread_of(model)  # calibrated residual spread: thresholds from one rate
        self.contact = None if spread is None else ContactTest(
            spread, cfg.false_alarms_per_hour, cfg.contact_statistic, cfg.release_ratio,
            cfg.release_s, dof=self.robot.dof)
        if self.contact is not None:
            self.detector = self.contact.detector
        self.model_kind = model_kind(model)
        self.collision_enabled = collision_enabled(self.model_kind, cfg.collision_without_model)
        self.model_warning = (no_model_warning(self.robot.name, self.collision_enabled)
                              if self.model_kind == "nominal" else None)
        self._rigid: NominalModel | None = None  # observer terms for black-box models
        self._has_rigid_body: bool | None = None  # decided on the first prediction
        self._has_friction: bool | None = None
        self.set_gravity(np.array(cfg.gravity))
        self.set_payload(cfg.payload_mass, np.array(cfg.payload_com))
        self._last_ns: int | None = None
        if callable(getattr(model, "reset_state", None)):  # a stateful model starts without history
            model.reset_state()
        self._check_num = 0.0
        self._check_den = 0.0
        self._check_n = 0
        self.effort_warning: str | None = None
        self.samples = 0
        self.resets = 0
        self.faults = 0  # non-finite states recovered from (status())
        self._fault: str | None = None  # while a fault lasts: its reason
        self._last_fault: str | None = None
        self.refused = 0  # samples with non-finite inputs, not processed
        self.labels = LabelCheck(self.joint_names, cfg.effort_check_samples)
        self._rate_steps: list[int] | None = [] if not cfg.rate_hz else None  # rate 0: measure it
        self._rotor = bool(getattr(model, "uses_rotor_acceleration", False))
        self._held: tuple | None = None  # latency_samples 1: the sample waiting for the next one
        self._last_step: np.ndarray | None = None  # its backward velocity step / dt
        self.gate_open = True  # collision detection enabled (robot / safety mode, freedrive)
        jac, jac_source = tool_jacobian(model, self.robot)
        jac = cached_jacobian(jac)  # shared with the contact test's force statistic
        self.wrench_sigma, self.wrench_sigma_source = self._torque_sigma(model)
        self.wrench = WrenchEstimator(jac, self.wrench_sigma, cfg.wrench_config(), jac_source)
        if self.contact is not None:
            self.contact.use_jacobian(jac)

    def _torque_sigma(self, model: DynamicsModel) -> tuple[np.ndarray, str]:
        """Per-joint free-motion torque std [N m] of the model (stored at training time), else
        the static collision thresholds / 3."""
        metrics = (getattr(model, "meta", None) or {}).get("metrics") or {}
        stored = metrics.get("free_motion_torque_rmse")
        if stored is not None and len(stored) == self.dof and all(float(x) > 0 for x in stored):
            return np.asarray(stored, dtype=float), "model file (free-motion residual)"
        return self.per_joint(self.config.threshold_static, "threshold_static") / 3.0, \
            "threshold_static / 3 (model file " \
            "has no free-motion residual)"

    def per_joint(self, values: Sequence[float], name: str) -> np.ndarray:
        """A per-joint setting for this robot's joints: one value each, or one value for all (the
        config holds a UR's six; equal values stand for any number of joints)."""
        arr = np.asarray(values, dtype=float).reshape(-1)
        if arr.size == self.dof:
            return arr
        if arr.size and np.all(arr == arr[0]):
            return np.full(self.dof, arr[0])
        raise ValueError(f"{name} has {arr.size} different values for the {self.dof} joints of "
                         f"{self.robot.name}: give one value or one per joint")

    def set_gate(self, open_: bool) -> None:
        """Enable / disable collision detection (robot not running, protective stop, freedrive):
        closed, the flag is False and any event ends; reopened, observer and detector restart."""
        if open_ and not self.gate_open:
            self.observer.reset()
            self.detector.reset()
            if self.contact is not None:
                self.contact.reset()
        elif not open_ and self.gate_open:
            self.detector.reset()
        self.gate_open = bool(open_)

    # -- runtime changes ------------------------------------------------------------------------
    def set_payload(self, mass: float, com: np.ndarray | None = None) -> None:
        """Payload on the flange (mass [kg], com [m] in tool0); takes effect on the next sample
        (ValueError outside the ranges of estimation/limits.py)."""
        _check_ranges(payload_mass=mass, **({} if com is None else {"payload_com": com}))
        self.adjust.set_payload(mass, com)

    def set_gravity(self, gravity: np.ndarray) -> None:
        """Gravity vector [m/s^2] in base; takes effect on the next sample (ValueError outside
        its range)."""
        _check_ranges(gravity=gravity)
        self.adjust.set_gravity(gravity)

    def set_thresholds(self, static: np.ndarray, velocity: np.ndarray,
                       acceleration: np.ndarray | None = None) -> None:
        """New collision thresholds [N m], [N m s/rad], [N m s^2/rad] per joint."""
        self.detector.static = self.per_joint(six(static, "threshold_static"), "threshold_static")
        self.detector.velocity = self.per_joint(six(velocity, "threshold_velocity"),
                                                "threshold_velocity")
        if acceleration is not None:
            self.detector.acceleration = self.per_joint(
                six(acceleration, "threshold_acceleration"), "threshold_acceleration")

    def set_observer_gain(self, gain: np.ndarray) -> None:
        """New per-joint observer gains [1/s]; the observer restarts."""
        self.observer = MomentumObserver(self.per_joint(six(gain, "observer_gain"), "observer_gain"))

    def set_release(self, ratio: float, seconds: float) -> None:
        """Hysteresis: release below ``ratio`` x threshold held for ``seconds``."""
        self.config = replace(self.config, release_ratio=float(ratio), release_s=float(seconds))
        self.detector.release_ratio, self.detector.release_ns = float(ratio), int(seconds * 1e9)

    def set_effort_is(self, kind: str) -> None:
        """What /joint_states effort holds (``current`` or ``torque``); restarts the filters."""
        self.config = replace(self.config, effort_is=kind)
        self.effort_warning = None
        self._check_n, self._check_num, self._check_den = 0, 0.0, 0.0
        self.reset()

    def reset(self) -> None:
        """Restart the acceleration filter, observer and detector (after a gap or a bag loop)."""
        self.flush()
        self._restart()

    def _restart(self) -> None:
        self._held = None
        self._last_step = None
        self.accel.reset()
        self.observer.reset()
        self.detector.reset()
        if self.contact is not None:
            self.contact.reset()
        reset_state = getattr(self.model, "reset_state", None)
        if callable(reset_state):
            reset_state()
        self._last_ns = None
        self.resets += 1

    def _observer_terms(self, pred: Prediction, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
                        ) -> tuple[np.ndarray, ...]:
        """H, Hdot, c, g, friction for the observer; the nominal rigid body (+ payload / gravity)
        where the model has none (black-box models), zero friction where it gives none."""
        H, Hdot, c, g, fr = pred.H, pred.Hdot, pred.c, pred.g, pred.tau_friction
        if self._has_rigid_body is None:
            self._has_rigid_body = bool(np.isfinite(H).all() and np.isfinite(Hdot).all()
                                        and np.isfinite(c).all() and np.isfinite(g).all())
            self._has_friction = bool(np.isfinite(fr).all())
        if not self._has_rigid_body:
            if self._rigid is None:
                self._rigid = NominalModel(load_robot(self.robot.params))
                self.warn(f"model {getattr(self.model, 'name', '?')} gives no H, C, g: the "
                          "momentum observer uses the nominal rigid-body model")
            rb = self.adjust.apply(self._rigid.predict(q, qd, qdd), q, qd, qdd, self.drive_gain)
            H, Hdot, c, g = rb.H, rb.Hdot, rb.c, rb.g
        if not self._has_friction:
            fr = np.where(np.isfinite(fr), fr, 0.0)
        return H, Hdot, c, g, fr

    def status(self) -> CoreStatus:
        """The core's health and state for /diagnostics (estimation/health.py judges it)."""
        warnings = tuple(w for w in (self.effort_warning, self.labels.warning, self.model_warning)
                         if w)
        cfg = self.config
        detection = ("off" if not self.collision_enabled else "on" if self.labels.warning is None
                     else "paused: currents look mislabelled")
        thresholds = (f"calibrated (false_alarms_per_hour {cfg.false_alarms_per_hour:g}, "
                      f"{cfg.contact_statistic})" if self.contact is not None else "static (params)")
        events = self.detector.events
        return CoreStatus(samples=self.samples, faults=self.faults, fault=self._fault,
                          last_fault=self._last_fault, refused=self.refused, warnings=warnings,
                          payload_mass=float(self.adjust.payload_mass),
                          collision=bool(self.detector.active), collision_detection=detection,
                          collision_thresholds=thresholds,
                          wrench_jacobian=self.wrench.source_name,
                          wrench_std_source=self.wrench_sigma_source,
                          wrench_std=tuple(float(x) for x in self.wrench.last_std),
                          wrench_bias=tuple(float(x) for x in self.wrench.bias),
                          last_event=events[-1] if events else None)

    @property
    def qdd_delay_s(self) -> float:
        """The causal acceleration filter's delay [s]."""
        return float(self.accel.delay_s)

    @property
    def wrench_gated(self) -> bool:
        """Calibrated model with ``wrench_gate``: the wrench is published only during a contact."""
        return self.contact is not None and self.config.wrench_gate

    def wrench_observable(self, std: np.ndarray) -> np.ndarray:
        """Per wrench axis: True where ``std`` stays below ``wrench_max_std``."""
        return observable(std, self.wrench.config)

    def flange_placement(self, q: np.ndarray) -> Placement:
        """tool0's placement (position, rotation) in the base frame at ``q``."""
        return self.robot.fk(q)

    def zero_wrench(self) -> np.ndarray:
        """The recent wrench estimate becomes its bias (ValueError when there is none yet)."""
        return self.wrench.zero()

    def reconfigure(self, changes: Mapping[str, Any], apply: bool = True) -> Reconfigured:
        """Change runtime parameters (names of :data:`RUNTIME`, EstimatorConfig's checks), without
        a restart; ``apply=False`` only judges them. Refused: nothing changes."""
        late = [name for name in changes if name not in RUNTIME]
        if late:
            return Reconfigured(False, f"'{late[0]}' is read at start-up; restart the node")
        try:
            cfg = replace(self.config, **changes)
            for name in changes.keys() & PER_JOINT:  # they fit this robot's joints
                self.per_joint(getattr(cfg, name), name)
        except (TypeError, ValueError) as error:
            return Reconfigured(False, str(error))
        if not apply:
            return Reconfigured(True, config=cfg)
        if changes.keys() & {"payload_mass", "payload_com"}:
            self.set_payload(cfg.payload_mass, np.array(cfg.payload_com))
        if "gravity" in changes:
            self.set_gravity(np.array(cfg.gravity))
        if changes.keys() & {"threshold_static", "threshold_velocity", "threshold_acceleration"}:
            self.set_thresholds(np.array(cfg.threshold_static), np.array(cfg.threshold_velocity),
                                np.array(cfg.threshold_acceleration))
        if "observer_gain" in changes:
            self.set_observer_gain(np.array(cfg.observer_gain))
        if changes.keys() & {"release_ratio", "release_s"}:
            self.set_release(cfg.release_ratio, cfg.release_s)
        if "effort_is" in changes:
            self.set_effort_is(cfg.effort_is)
        self.config = cfg
        return Reconfigured(True, config=cfg)

    def _fail(self, what: str, stamp_ns: int) -> None:
        """A non-finite value reached the state: restart it all (the next finite sample starts
        afresh, the collision flag is released) and keep the reason until a finite output."""
        self.faults += 1
        self._fault = self._last_fault = f"{what} at {stamp_ns} ns"
        self._restart()
        self.warn(f"non-finite {what} at {stamp_ns} ns: estimator reset (filter, observer, "
                  "collision flag)")

    # -- conversions ----------------------------------------------------------------------------
    def to_current(self, effort: np.ndarray, source: str) -> np.ndarray:
        """Measured motor current [A] from an effort: /motor_currents is current; /joint_states
        effort is what ``effort_is`` says (torque is divided by the drive gain)."""
        if source == "motor_currents" or self.config.effort_is == "current":
            return effort
        return effort / self.drive_gain

    def _check_effort(self, measured: np.ndarray, predicted: np.ndarray, source: str) -> None:
        """Warn once when the measured magnitudes look like the other kind (torque vs current)."""
        n_max = self.config.effort_check_samples
        if self._check_n >= n_max or n_max <= 0:
            return
        m, p = np.atleast_2d(measured)[:, 1:3], np.atleast_2d(predicted)[:, 1:3]
        self._check_num += float(np.sum(m * p))
        self._check_den += float(np.sum(p * p))
        self._check_n += m.shape[0]
        if self._check_n < n_max or self._check_den <= 0:
            return
        scale = self._check_num / self._check_den
        gain = float(np.mean(self.drive_gain[1:3]))
        kind = "motor current" if source == "motor_currents" else f"{self.config.effort_is}"
        if scale > 3.0:
            self.effort_warning = (f"measured efforts are {scale:.1f} x the predicted currents "
                                   f"(drive gain ~{gain:.1f}): they look like joint torques, but "
                                   f"are read as {kind}; set effort_is: torque")
        elif scale < 1.0 / 3.0 and self.config.effort_is == "torque" and source != "motor_currents":
            self.effort_warning = (f"efforts read as torque give currents {scale:.2f} x the "
                                   "predicted ones: they look like motor currents; set "
                                   "effort_is: current")
        if self.effort_warning:
            self.warn(self.effort_warning)

    @property
    def detecting(self) -> bool:
        """Collision detection runs: gate open, an identified model (or forced), and currents that
        do not look mislabelled (their residual would be another joint's current)."""
        return self.gate_open and self.collision_enabled and self.labels.warning is None

    def _check_labels(self, measured: np.ndarray, predicted: np.ndarray, source: str) -> None:
        """Warn when the measured currents fit other joints' predictions (estimation/labels.py);
        collision detection pauses (the flag is released) while they do."""
        before = self.labels.warning
        self.labels.update(measured, predicted, source)
        if self.labels.warning and before is None:
            self.detector.reset()
            self.warn(self.labels.warning + "; collision detection paused")

    def _adopt_rate(self, steps_ns: np.ndarray) -> None:
        """With ``rate_hz: 0``: redesign the acceleration filter for the measured sample rate when
        it differs from the robot's nominal RTDE rate by more than 20 % (e.g. a CB3 at 125 Hz)."""
        self._rate_steps = None
        steps = steps_ns[steps_ns > 0]
        if steps.size == 0:
            return
        rate = 1e9 / float(np.median(steps))
        if abs(rate * self.nominal_dt - 1.0) > 0.2:
            cutoff = min(self.config.accel_cutoff_hz, 0.4 * rate)
            previous = self.accel
            self.accel = CausalAcceleration(rate, cutoff, self.dof)
            self.accel.continue_from(previous)
            self.nominal_dt = 1.0 / rate
            logger.info("measured input rate %.1f Hz: acceleration filter redesigned "
                        "(cutoff %.1f Hz, delay %.1f ms)", rate, cutoff, self.accel.delay_s * 1e3)

    # -- one sample -----------------------------------------------------------------------------
    def process(self, sample: SyncedSample) -> EstimatorOutput | None:
        """Outputs for one synchronised sample (None when it has no usable effort). With
        ``latency_samples: 1`` the outputs are those of the previous sample (its rotor term needs
        this sample's velocity); :meth:`flush` releases the last one."""
        if sample.effort is None:
            return None
        stamp = sample.stamp_ns
        if not all_finite(sample.q, sample.qd, sample.effort,
                       *(() if sample.wrench is None else (sample.wrench,))):
            self.refused += 1
            self.warn(f"sample {stamp} ns has non-finite inputs: skipped")
            return None
        released = None
        if sample.reset or self._last_ns is None or stamp - self._last_ns > self.config.max_gap_s * 1e9 \
                or stamp <= self._last_ns:
            released = self.flush()
            if self._last_ns is not None:
                self.reset()
            dt = self.nominal_dt
            first = True
        else:
            dt = (stamp - self._last_ns) * 1e-9
            first = False
            if self._rate_steps is not None:
                self._rate_steps.append(stamp - self._last_ns)
                if len(self._rate_steps) >= 50:
                    self._adopt_rate(np.array(self._rate_steps))
        self._last_ns = stamp
        with np.errstate(all="ignore"):  # one context for the filter and the outputs
            return self._advance(sample, dt, first, released)

    def _advance(self, sample: SyncedSample, dt: float, first: bool,
                 released: EstimatorOutput | None) -> EstimatorOutput | None:
        """:meth:`process` after the stamp checks: filter, hold (``latency_samples``), outputs."""
        qdd = self.accel.update(sample.qd, dt)
        if not all_finite(qdd):
            self._fail("joint acceleration", sample.stamp_ns)
            return released
        current = self.to_current(sample.effort, sample.effort_source)
        now = (sample, current, qdd, dt)
        if not self.config.latency_samples:
            return self._outputs(now, None)
        held, self._held = self._held, now
        if held is None or first:
            return released
        step = (sample.qd - held[0].qd) / dt  # forward difference of the held sample
        return self._outputs(held, step)

    def flush(self) -> EstimatorOutput | None:
        """Release the held sample (``latency_samples: 1``): end of a stream, a gap, a reset."""
        held, self._held = self._held, None
        if held is None:
            return None
        return self._finish(held, self._last_step)

    def _finish(self, item: tuple, qdd_motor: np.ndarray | None) -> EstimatorOutput | None:
        """The outputs of one sample; None (and a restart) when anything in them is not finite."""
        with np.errstate(all="ignore"):
            return self._outputs(item, qdd_motor)

    def _outputs(self, item: tuple, qdd_motor: np.ndarray | None) -> EstimatorOutput | None:
        sample, current, qdd, dt = item
        stamp, q, qd, wrench = sample.stamp_ns, sample.q, sample.qd, sample.wrench
        self._last_step = qdd_motor  # the backward difference of the next sample to finish
        extra = {"qdd_motor": qdd_motor[None]} if self._rotor and qdd_motor is not None else {}
        pred = self.model.predict(q, qd, qdd, wrench, **extra)
        pred = self.adjust.apply(pred, q[None], qd[None], qdd[None], self.drive_gain)
        tau_m = self.drive_gain * current
        tau_rb = pred.tau[0] - pred.tau_external[0]
        if not all_finite(pred.current[0], tau_rb, pred.tau_external[0]):
            self._fail("model prediction", stamp)
            return None
        H, Hdot, c, g, fr = (x[0] for x in self._observer_terms(pred, q[None], qd[None], qdd[None]))
        beta = tau_m - fr + Hdot @ qd - c - g
        p = H @ qd
        if not all_finite(p, beta):
            self._fail("observer terms (H, C, g, friction)", stamp)
            return None
        r = self.observer.update(p, beta, dt)
        tau_ext = tau_rb - tau_m
        if not all_finite(r, tau_ext):
            self._fail("residual or wrench", stamp)
            return None
        detect = self.detecting
        dev, sigma = r, None
        if self.contact is not None:
            flag, dev, sigma = self.contact.step(r, qd, qdd, H, dt, stamp, detect, qdd_motor, q=q)
        else:
            flag = self.detector.update(r, qd, stamp, qdd) if detect else False
        F, std = self.wrench.update(q, dev if self.wrench.config.source == "residual" else tau_ext,
                                    sigma)
        if not all_finite(F):
            self._fail("residual or wrench", stamp)
            return None
        if self.contact is not None and self.config.wrench_gate and not flag:
            F = np.zeros(6)  # calibrated: a wrench only while a contact is detected
        self._check_effort(current, pred.current[0], sample.effort_source)
        self._check_labels(current, pred.current[0], sample.effort_source)
        self.samples += 1
        self._fault = None
        return EstimatorOutput(stamp, pred.current[0], tau_ext, r, flag, current, qdd,
                               None if wrench is None else -pred.tau_external[0], F, std, sigma)

    def _count_batch_faults(self, out: BatchOutput, a: int, b: int) -> None:
        """Rows of a batch whose outputs are not finite: counted as faults (the observer and the
        detector restarted on them; the rows are NaN, the next finite row starts afresh)."""
        with np.errstate(invalid="ignore"):
            bad = ~(np.isfinite(out.residual[a:b]).all(1)
                    & np.isfinite(out.predicted_current[a:b]).all(1)
                    & np.isfinite(out.external_torque[a:b]).all(1))
        if bad.any():
            self.faults += int(bad.sum())
            last = a + int(np.flatnonzero(bad)[-1])
            self._last_fault = f"non-finite outputs at {int(out.stamps[last])} ns"
        self._fault = self._last_fault if bad.size and bad[-1] else None

    # -- a batch (replay) -----------------------------------------------------------------------
    def process_batch(self, stamps: np.ndarray, q: np.ndarray, qd: np.ndarray, effort: np.ndarray,
                      wrench: np.ndarray | None = None, effort_source: str = "motor_currents",
                      chunk: int = 4096) -> BatchOutput:
        """The same computation as ``process`` over (N, 6) arrays (stamps int ns, increasing)."""
        stamps = np.asarray(stamps, dtype=np.int64)
        n = stamps.shape[0]
        current = self.to_current(np.asarray(effort, dtype=float), effort_source)
        dof = self.dof
        out = BatchOutput(stamps, np.empty((n, dof)), np.empty((n, dof)), np.empty((n, dof)),
                          np.zeros(n, dtype=bool), current, np.empty((n, dof)),
                          None if wrench is None else np.empty((n, dof)), [],
                          np.empty((n, 6)), np.empty((n, 6)),  # the 6-D tool wrench
                          None if self.contact is None else np.empty((n, dof)))
        motor = np.zeros((n, dof)) if self._rotor and self.config.latency_samples else None
        first_event = len(self.detector.events)
        if self._rate_steps is not None and n > 50:
            self._adopt_rate(np.diff(stamps[:1000]))
        prev = np.int64(stamps[0] if self._last_ns is None else self._last_ns) if n else 0
        steps = np.diff(stamps, prepend=prev) if n else np.zeros(0, dtype=np.int64)
        bad = (steps > self.config.max_gap_s * 1e9) | (steps <= 0)
        if n and self._last_ns is None:
            bad[0] = True
        starts = [int(k) for k in np.flatnonzero(bad)]
        if not starts or starts[0] != 0:
            starts.insert(0, 0)
        for a, b in zip(starts, starts[1:] + [n]):
            dt = steps[a:b] * 1e-9
            if bad[a]:
                if self._last_ns is not None:
                    self.reset()
                dt[0] = self.nominal_dt
            out.qdd[a:b] = self.accel.run(qd[a:b], dt)
            if motor is not None and b - a >= 2:  # what the stream gets one sample late
                motor[a:b] = motor_acceleration(qd[a:b], stamps[a:b] * 1e-9)
            for c0 in range(a, b, chunk):
                c1 = min(b, c0 + chunk)
                mc = None if motor is None or b - a < 2 else motor[c0:c1]
                self._batch_chunk(out, c0, c1, q, qd, current, wrench, dt[c0 - a:c1 - a],
                                  effort_source, mc)
            self._last_ns = int(stamps[b - 1])
        out.events = self.detector.events[first_event:]
        return out

    def _batch_chunk(self, out: BatchOutput, a: int, b: int, q: np.ndarray, qd: np.ndarray,
                     current: np.ndarray, wrench: np.ndarray | None, dt: np.ndarray,
                     effort_source: str, qdd_motor: np.ndarray | None = None) -> None:
        w = None if wrench is None else wrench[a:b]
        qs, qds, qdds = q[a:b], qd[a:b], out.qdd[a:b]
        extra = {} if qdd_motor is None else {"qdd_motor": qdd_motor}
        pred: Prediction = self.model.predict(qs, qds, qdds, w, **extra)
        pred = self.adjust.apply(pred, qs, qds, qdds, self.drive_gain)
        tau_m = self.drive_gain * current[a:b]
        out.predicted_current[a:b] = pred.current
        out.external_torque[a:b] = pred.tau - pred.tau_external - tau_m
        if out.sensor_torque is not None:
            out.sensor_torque[a:b] = -pred.tau_external
        H, Hdot, c, g, fr = self._observer_terms(pred, qs, qds, qdds)
        p = np.einsum("nij,nj->ni", H, qds)
        beta = tau_m - fr + np.einsum("nij,nj->ni", Hdot, qds) - c - g
        out.residual[a:b] = self.observer.run(p, beta, dt)
        det = self.detector
        flags = out.collision
        residual = out.residual
        detect = self.detecting
        dev, sigma = residual[a:b], None
        if self.contact is not None:
            _, dev, sigma = self.contact.run(residual[a:b], qs, qds, qdds, H, dt, out.stamps[a:b],
                                             detect, qdd_motor, flags[a:b], None,
                                             out.residual_sigma[a:b])
        elif detect:
            for k, stamp in enumerate(out.stamps[a:b].tolist(), start=a):
                flags[k] = det.update(residual[k], qd[k], stamp, qdds[k - a])
        source = dev if self.wrench.config.source == "residual" else out.external_torque[a:b]
        out.wrench[a:b], out.wrench_std[a:b] = self.wrench.run(qs, source, sigma)
        if self.contact is not None and self.config.wrench_gate:  # only while in contact
            out.wrench[a:b][~flags[a:b]] = 0.0
        self._count_batch_faults(out, a, b)
        self._check_effort(current[a:b], pred.current, effort_source)
        self._check_labels(current[a:b], pred.current, effort_source)
        self.samples += b - a
