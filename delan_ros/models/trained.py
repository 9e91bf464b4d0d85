"""A trained zoo model behind the :class:`~delan_ros.models.prediction.DynamicsModel` protocol (numpy).

Inference runs the same generic code as training with numpy arrays (no torch ops, no autograd).
Motor models with the presliding term are *stateful*: rows of one ``predict`` call and successive
calls are taken as consecutive samples of one motion (the estimator's streaming case); call
:meth:`TrainedModel.reset_state` before an unrelated trajectory, or pass ``z`` explicitly.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

import numpy as np

from delan_ros.models import fast
from delan_ros.models.nominal import nominal_terms
from delan_ros.models.prediction import Prediction, as_batch
from delan_ros.models.motor import motor_friction, play_operator, presliding_state
from delan_ros.models.networks import cache_positive
from delan_ros.models.terms.friction_memory import STATE_KEY
from delan_ros.models.zoo import ZooModel
from delan_ros.robot.model import RobotModel


class TrainedModel:
    """A trained model: ``predict`` currents and the torque split (DynamicsModel protocol)."""

    def __init__(self, net: ZooModel, *, robot: str, joint_names: tuple[str, ...],
                 meta: dict[str, Any] | None = None, robot_model: RobotModel | None = None) -> None:
        self.net = net.eval()
        if robot_model is None and net.uses_nominal:  # the robot is resolved where the model is made
            raise ValueError(f"{net.spec.name} needs its nominal robot model (robot_model=)")
        self.robot_model = robot_model  # the nominal model (saved in the model file)
        self.name = net.spec.name
        self.spec = net.spec
        self.robot = robot
        self.joint_names = tuple(joint_names)
        self.meta = dict(meta or {})
        self.P = cache_positive(net.numpy_params())
        self.prior_model = robot_model  # the prior with the model's physical terms folded in
        for term in net.model_terms:
            if hasattr(term, "cache"):
                term.cache(self.P)  # parameter-only factors for inference, computed once
        for term in net.model_terms:
            if hasattr(term, "fold_prior"):
                self.prior_model = term.fold_prior(self.prior_model, self.P)
        self.drive_gain = np.asarray(net.drive_gain(np, self.P), dtype=np.float64).copy()
        self.delta = np.full(net.n, net.config.presliding_delta)
        self.play = float(net.config.presliding_play)  # play width on q before z [rad]
        self.memory_terms = [t for t in net.model_terms if getattr(t, "stateful", False)]
        self._memory_x0 = [np.asarray(t.x0(np, self.P), dtype=np.float64) for t in self.memory_terms]
        self.fast = None  # fused inference path (delan_ros.models.fast), None: reference path only
        if fast.supports(net):
            self.fast = fast.FastPredictor(net, self.P, self.drive_gain, self.prior_model)
        self.reset_state()

    @property
    def uses_wrench(self) -> bool:
        return self.spec.uses_wrench

    @property
    def uses_presliding(self) -> bool:
        return self.net.uses_presliding

    @property
    def uses_rotor_acceleration(self) -> bool:
        """True when ``predict(..., qdd_motor=...)`` adds the rotor term (see :mod:`motor`)."""
        return self.net.uses_rotor_acceleration

    @property
    def batch_float32(self) -> bool:
        """True: batches of ``fast.FLOAT32_MIN_BATCH`` rows or more run the networks and the nominal
        prior in float32 (about 1.5x faster; current error ~1e-6 A). False: float64 throughout."""
        return self.fast is not None and self.fast.batch_float32

    @batch_float32.setter
    def batch_float32(self, value: bool) -> None:
        if self.fast is not None:
            self.fast.batch_float32 = bool(value)

    def reset_state(self) -> None:
        """Forget the motion history (presliding and friction-memory states back to 0)."""
        self._q_prev: np.ndarray | None = None
        self._z_prev: np.ndarray | None = None
        self._memory_prev: list[np.ndarray | None] = [None] * len(self.memory_terms)

    @property
    def stateful(self) -> bool:
        """True when predictions depend on the motion history (call :meth:`reset_state` between runs)."""
        return self.uses_presliding or bool(self.memory_terms)

    def _played(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(played positions of q, the played position before q[0] or None), continuing the stored path."""
        q_prev = self._q_prev
        if self.play > 0:
            if q.shape[0] == 1 and q_prev is not None:  # the play operator's one step
                qe = np.minimum(np.maximum(q_prev, q - self.play), q + self.play)
            else:
                qe = play_operator(q, self.play, q_prev=q_prev)
        else:
            qe = q
        self._q_prev = qe[-1].copy()
        return qe, q_prev

    def presliding(self, q: np.ndarray, trajectory: np.ndarray | None = None) -> np.ndarray:
        """Presliding state of consecutive rows q (N, n), continuing from the stored state."""
        if trajectory is not None:  # whole trajectories: no streaming state
            qe = play_operator(q, self.play, trajectory=trajectory) if self.play > 0 else q
            return presliding_state(qe, self.delta, trajectory=trajectory)
        z, _ = self._states(q)
        return z

    def _states(self, q: np.ndarray) -> tuple[np.ndarray | None, dict[str, np.ndarray] | None]:
        """(presliding z, the stateful terms' states) of consecutive rows q, continuing the stored
        history; both integrate the same played path."""
        qe, q_prev = self._played(q)
        z = None
        if self.uses_presliding:
            if q.shape[0] == 1 and q_prev is not None:  # streaming fast path
                dq = qe[0] - q_prev
                s = np.sign(dq)
                z = (s + (self._z_prev - s) * np.exp(-np.abs(dq) / self.delta))[None]
            else:
                z = presliding_state(qe, self.delta, q_prev=q_prev, z_prev=self._z_prev)
            self._z_prev = z[-1].copy()
        states = None
        if self.memory_terms:
            states = {}
            for k, term in enumerate(self.memory_terms):
                prev = self._memory_prev[k]
                if q.shape[0] == 1 and q_prev is not None:  # streaming: the exact Dahl step
                    dq = qe[0] - q_prev
                    s = np.sign(dq)
                    zm = (s + (prev - s) * np.exp(-np.abs(dq) / self._memory_x0[k]))[None]
                else:
                    zm = term.state(self.P, qe, q_prev, prev)
                self._memory_prev[k] = zm[-1].copy()
                states[STATE_KEY] = zm
        return z, states

    def predict(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                wrench: np.ndarray | None = None, *, z: np.ndarray | None = None,
                qdd_motor: np.ndarray | None = None, memory: np.ndarray | None = None) -> Prediction:
        """Predicted current [A] and torque split for (6,) or (N, 6) inputs.

        Args:
            q, qd, qdd: joint positions [rad], velocities [rad/s], accelerations [rad/s^2].
            wrench: environment wrench on the flange in tool0 [N, N m] (used by jf / kf models).
            z: presliding state (N, 6); memory: friction-memory state (N, 6) of the stateful term
                (:mod:`delan_ros.models.terms.friction_memory`). Both None: integrated from q,
                continuing the stored history (streaming, see module doc); else the caller's
                (a missing memory state is 0) and the stored history is left as it is.
            qdd_motor: raw forward-difference accelerations [rad/s^2]
                (:func:`delan_ros.models.motor.motor_acceleration`, offline only); None: the
                rotor term is left out (streaming).
        """
        q, qd, qdd, wrench, z, qdd_motor, memory = as_batch(q, qd, qdd, wrench, z, qdd_motor, memory)
        z, states = self._history(q, z, memory)
        if self.fast is None:
            return self._predict_reference(q, qd, qdd, wrench, z, qdd_motor, states)
        pred = self.fast.predict(q, qd, qdd, wrench if self.uses_wrench else None, z, states)
        rotor = None if qdd_motor is None else self.net.rotor_torque(np, self.P, qdd, qdd_motor)
        if rotor is None:  # additive: outside the fused path
            return pred
        return replace(pred, tau_inertial=pred.tau_inertial + rotor, tau=pred.tau + rotor,
                       current=pred.current + rotor / self.drive_gain)

    def predict_reference(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                          wrench: np.ndarray | None = None, *, z: np.ndarray | None = None,
                          qdd_motor: np.ndarray | None = None, memory: np.ndarray | None = None
                          ) -> Prediction:
        """:meth:`predict` through the generic :meth:`ZooModel.terms` (the reference of the fast path)."""
        q, qd, qdd, wrench, z, qdd_motor, memory = as_batch(q, qd, qdd, wrench, z, qdd_motor, memory)
        z, states = self._history(q, z, memory)
        return self._predict_reference(q, qd, qdd, wrench, z, qdd_motor, states)

    def _history(self, q: np.ndarray, z: np.ndarray | None, memory: np.ndarray | None
                 ) -> tuple[np.ndarray | None, dict[str, np.ndarray] | None]:
        """The presliding z and the stateful terms' states of q: integrated from the stored history
        when neither is given; otherwise the caller's (a missing memory state is 0), history untouched."""
        if not self.stateful:
            return z, None
        if z is None and memory is None:
            return self._states(q)
        if not self.memory_terms:
            return z, None
        return z, {STATE_KEY: np.zeros_like(q) if memory is None else memory}

    def _predict_reference(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                           wrench: np.ndarray | None, z: np.ndarray | None,
                           qdd_motor: np.ndarray | None = None,
                           states: dict[str, np.ndarray] | None = None) -> Prediction:
        nominal = self._nominal(q, qd)
        if states:
            nominal = {**(nominal or {}), **states}
        out = self.net.terms(np, self.P, q, qd, qdd, wrench if self.uses_wrench else None, z, nominal,
                             qdd_motor)
        n, dof = q.shape
        missing = {}  # what a model without the part reports: NaN (unknown), no external torque
        for f in fields(Prediction):
            if out.get(f.name) is None:
                shape = (n, dof, dof) if f.name in ("H", "Hdot") else (n, dof)
                missing[f.name] = np.full(shape, 0.0 if f.name == "tau_external" else np.nan)
        return Prediction(**{f.name: out[f.name] for f in fields(Prediction) if f.name not in missing},
                          **missing)

    def _nominal(self, q: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray] | None:
        if not self.net.uses_nominal:
            return None
        return nominal_terms(self.prior_model, q, qd, rigid=self.net.nominal_rigid,
                             kinematics=self.net.nominal_kinematics)

    def friction(self, qd: np.ndarray, tau_rb: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        """Eq. 7-9 friction [N m] (+ presliding, offset) of a motor model for velocities and rigid-body
        torques (N, 6); without the additive model terms (``predict`` has them in tau_friction)."""
        if self.spec.friction != "motor":
            raise ValueError(f"model '{self.name}' has no motor friction model")
        qd, tau_rb, z = as_batch(qd, tau_rb, z)
        r = self.P["gear"] * np.exp(self.P["log_r"])
        tau = motor_friction(np, self.P, "mf", qd, tau_rb, z if self.uses_presliding else None, r)
        return tau + self.P["offset"] * self.drive_gain

    def kinematics(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Learned kinematic outputs for q (N, 6): ``p``, ``R``, ``J_base`` (kf) or ``J_local`` (jf)."""
        (q,) = as_batch(q)
        out = self.net.terms(np, self.P, q, q * 0, q * 0, None, None, self._nominal(q, q * 0))
        return {k: out[k] for k in ("p", "R", "J_base", "J_local") if k in out}
