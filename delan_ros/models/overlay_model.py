"""A ``delan diagnose --write-overlay`` file as a model: the calibrated physics of one unit.

Nominal rigid body (Pinocchio) changed by the overlay's ``payload`` / ``gravity_tilt``, plus its
friction terms, rotor inertia, drive gains and current offsets (CONTRACT section 6; the same forward
functions as ``delan simulate --effects`` and ``delan diagnose --extends``:
:func:`delan_ros.sim.effects.apply_effects`). Behind the :class:`DynamicsModel` protocol:

- ``rotor_inertia`` is part of the mass matrix (``H + diag(I_a)``), so the momentum observer sees it;
- the friction terms are ``tau_friction``; a ``current_offset`` o is carried there as the constant
  motor torque ``drive_gain * o`` so that ``current = tau / drive_gain`` holds, as for every model;
- ``drive_gain`` is the gain of ``drive_gain_error`` when the overlay has one, else the nominal gain;
- ``external_wrench`` needs no parameter (the wrench input always enters as ``-J^T F``) and
  ``time_delay`` is not applied sample by sample (named in ``not_applied``);
- a *stateful* effect (``friction_memory``, Dahl) is carried causally as by the trained models
  (:class:`~delan_ros.models.trained.TrainedModel`): the rows of one ``predict`` call and successive
  calls are consecutive samples of one motion (the estimator core's streaming and its replay), the
  state is integrated along them by the component's own :meth:`~delan_ros.sim.catalogue.base.Effect.path_state`
  (the catalogue's one Dahl integral) and :meth:`OverlayModel.reset_state` (the core calls it on
  every gap) starts again at the component's start state.

Each of these is decided by the components' hooks (stage, ``armature``, ``wrench_term``), not by name.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from delan_ros.models.nominal import nominal_terms
from delan_ros.models.prediction import Prediction, as_batch
from delan_ros.robot.model import RobotModel, load_robot
from delan_ros.robot.params import RobotParams
from delan_ros.sim.effects import EffectsLike, as_effects, modified_model
from delan_ros.sim.overlay import read_overlay

OVERLAY_SUFFIXES = (".yaml", ".yml")


def is_overlay_path(path: str | Path) -> bool:
    """True for a YAML file (an overlay), False for a trained model file (.pt)."""
    return Path(path).suffix.lower() in OVERLAY_SUFFIXES


class OverlayModel:
    """Nominal model + the effects of a params overlay (see the module doc)."""

    kind = "overlay"

    def __init__(self, robot_model: RobotModel, effects: EffectsLike, name: str = "overlay") -> None:
        self.robot_model = robot_model
        self.meta: dict[str, Any] = {}  # e.g. the residual spread of `delan calibrate`
        self.robot = robot_model.name
        self.name = name
        self.joint_names = tuple(robot_model.joint_names)
        dof = robot_model.dof
        self.effects = fx = as_effects(effects, dof=dof)
        gains = fx.in_stage("gain")
        gain = gains[-1][0].gain(gains[-1][1]) if gains else robot_model.drive_gain
        self.drive_gain = np.asarray(gain, dtype=np.float64).reshape(dof).copy()
        # the rigid body with the overlay's payload / tilt (a new model; robot_model is unchanged)
        self._rigid_model = modified_model(robot_model, fx.where(lambda c: c.acts_on == "model"))
        # reflected inertias go into H, the wrench term is the wrench input: the rest is friction
        self._torque_effects = fx.where(lambda c: c.acts_on in ("model", "torque")
                                        and not c.wrench_term and c.armature(fx[c.name]) is None)
        self._rotor = np.zeros(dof)
        for comp_name, params in fx.items():
            extra = fx.component(comp_name).armature(params)
            if extra is not None:
                self._rotor = self._rotor + np.asarray(extra, dtype=float).reshape(dof)
        offset = sum((comp.current(p, 1)[0] for comp, p in fx.in_stage("current")), np.zeros(dof))
        self._offset_torque = self.drive_gain * np.asarray(offset, dtype=float).reshape(dof)
        self.not_applied = tuple(comp.name for comp, _ in fx.in_stage("timing"))
        self._memory = [(comp, p) for comp, p in self._torque_effects.in_stage("torque") if comp.stateful]
        self.reset_state()

    @property
    def stateful(self) -> bool:
        """True when predictions depend on the motion history (call :meth:`reset_state` between runs)."""
        return bool(self._memory)

    def reset_state(self) -> None:
        """Forget the motion history (the stateful effects restart at their start state)."""
        self._q_prev: np.ndarray | None = None
        self._state_prev: dict[str, np.ndarray | None] = {comp.name: None for comp, _ in self._memory}

    def _states(self, q: np.ndarray) -> dict[str, np.ndarray] | None:
        """The stateful effects' states (N, dof) at the rows of q, continuing the stored history."""
        if not self._memory:
            return None
        out = {}
        for comp, p in self._memory:
            out[comp.name] = comp.path_state(self._state_prev[comp.name], self._q_prev, q, p)
            self._state_prev[comp.name] = out[comp.name][-1].copy()
        self._q_prev = q[-1].copy()
        return out

    def predict(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                wrench: np.ndarray | None = None) -> Prediction:
        """Currents and torque split for (dof,) or (N, dof) inputs (wrench: env on flange, tool0);
        the rows continue the stored motion history (see the module doc)."""
        from delan_ros.sim.effects import motor_response

        rm = self.robot_model
        q, qd, qdd = as_batch(q, qd, qdd, dof=rm.dof)
        (wrench,) = as_batch(wrench)  # a wrench has 6 values whatever the arm
        n = q.shape[0]
        nom = nominal_terms(self._rigid_model, q, qd)
        H = nom["H"] + np.diag(self._rotor)[None]
        c, g = nom["c"], nom["g"]
        tau_inertial = np.einsum("nij,nj->ni", H, qdd)
        tau_torque = motor_response(rm, q, qd, qdd, self._torque_effects, state=self._states(q)).tau
        tau_rb = np.einsum("nij,nj->ni", nom["H"], qdd) + c + g
        friction = tau_torque - tau_rb + self._offset_torque
        tau_external = np.zeros((n, rm.dof)) if wrench is None else -rm.wrench_torque_batch(q, wrench)
        tau = tau_inertial + c + g + friction + tau_external
        return Prediction(current=tau / self.drive_gain, tau=tau, tau_inertial=tau_inertial,
                          tau_coriolis=c.copy(), tau_gravity=g.copy(), tau_friction=friction,
                          tau_external=tau_external, H=H, Hdot=nom["Hdot"], c=c, g=g)


def load_overlay_model(path: str | Path, robot: RobotParams | str | None = None) -> OverlayModel:
    """An overlay file as a model; ``robot`` (if given) must be the overlay's robot.

    Raises:
        ValueError: not an overlay, another robot, bad effects (naming the file).
    """
    overlay = read_overlay(path, robot.name if isinstance(robot, RobotParams) else robot)
    if overlay.robot is None and robot is None:
        raise ValueError(f"{path}: overlay names no robot; give the robot")
    arm = robot if isinstance(robot, RobotParams) else str(robot if robot is not None else overlay.robot)
    model = OverlayModel(load_robot(arm), overlay.effects,
                         name=str(path))
    model.meta = {"residual_spread": overlay.residual_spread}  # delan calibrate
    return model
