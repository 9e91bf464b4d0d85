"""Closed-loop tracking (paper section 4.3): computed-torque control of a simulated arm.

Controller (Eq. 24-25), evaluated at every RK4 stage of the ``rate_hz`` (>= 1 kHz) integration
(``hold=True``: once per step, zero-order hold, as a digital controller would):
``u = qdd_d + Kp (q_d - q) + Kv (qd_d - qd)``, commanded current = feed-forward model at (q, qd, u)
(``predict(q, qd, u, wrench).current`` for a :class:`~delan_ros.models.inference.DynamicsModel`, or
``rnea(q, qd, u, wrench) / drive_gain`` for a :class:`~delan_ros.robot.model.RobotModel`; with
``law="eq24"`` only ``(H u + c + g) / drive_gain`` of the model); the measured wrench is passed to the
model when ``pass_wrench``.

Plant (RK4 on forward dynamics, Pinocchio ABA): ``M qdd + c + g = i_cmd * gain_true - tau_f + J^T F``
with the plant effects of the catalogue: ``payload`` / ``gravity_tilt`` change the plant model,
``rotor_inertia`` is the ABA armature, friction (the catalogue's friction components in its order:
viscous, Coulomb, asymmetric Coulomb, Stribeck, friction memory; the power flow of asymmetric
Coulomb decided by the nominal rigid-body torque at the commanded acceleration; the state of a
stateful one, the Dahl friction of ``friction_memory``, held over each step and advanced along the
path after it) opposes the motion, ``drive_gain_error`` sets
``gain_true``; ``current_offset`` and ``time_delay`` only change measured currents, so they do not act
on the plant. ``external_wrench`` is the disturbance itself.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from delan_ros.robot.model import RobotModel
from delan_ros.sim import effects as fx
from delan_ros.sim.catalogue import TermInputs
from delan_ros.sim.effects import Effects, EffectsLike, as_effects
from delan_ros.sim.forces import ForceSignal
from delan_ros.sim.trajectories import Fourier, PointToPoint

DEFAULT_KP = 25.0  # [1/s^2] low gains (paper: "relatively low values")
DEFAULT_KV = 10.0  # [1/s]  (critically damped for Kp = 25)
FEEDFORWARD_LAWS = ("full", "eq24")


@dataclass
class ClosedLoopResult:
    """Logged closed-loop run at the control rate.

    Attributes:
        t: (N,) [s]; q, qd: (N, 6) actual; q_des, qd_des: (N, 6) desired; current: (N, 6) commanded
        motor current [A]; tau: (N, 6) torque the drives produced [N m]; wrench: (N, 6) disturbance in
        tool0 (zeros without one); wall_s: seconds of computation.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    current: np.ndarray
    tau: np.ndarray
    wrench: np.ndarray
    wall_s: float

    @property
    def rmse(self) -> np.ndarray:
        """Joint tracking RMSE (6,) [rad] (paper Table 5)."""
        return np.sqrt(np.mean((self.q - self.q_des) ** 2, axis=0))

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return float(self.t[-1] + (self.t[1] - self.t[0])) / max(self.wall_s, 1e-12)


def _friction(effects: Effects, x: TermInputs) -> np.ndarray:
    """Plant friction (6,) [N m]: the catalogue's friction components, same order and torque as
    :func:`~delan_ros.sim.effects.apply_effects`."""
    return fx.torque_terms(effects, x, friction_only=True)


def _feedforward(model: Any, law: str) -> tuple[Any, np.ndarray | None]:
    """(callable (q, qd, u, wrench) -> commanded current (6,), the model's drive gain or None)."""
    if law not in FEEDFORWARD_LAWS:
        raise ValueError(f"unknown feed-forward law '{law}': expected one of {', '.join(FEEDFORWARD_LAWS)}")
    if isinstance(model, RobotModel):
        def current(q: np.ndarray, qd: np.ndarray, u: np.ndarray, w: np.ndarray | None) -> np.ndarray:
            return model.rnea(q, qd, u, w if law == "full" else None) / model.drive_gain
        return current, model.drive_gain
    if not hasattr(model, "predict"):
        raise ValueError("feed-forward model must be a RobotModel or have predict(q, qd, qdd, wrench)")
    gain = np.asarray(model.drive_gain, dtype=float)

    def current_pred(q: np.ndarray, qd: np.ndarray, u: np.ndarray, w: np.ndarray | None) -> np.ndarray:
        pred = model.predict(q[None], qd[None], u[None], None if w is None else w[None])
        if law == "eq24":
            return (pred.H[0] @ u + pred.c[0] + pred.g[0]) / gain
        return np.asarray(pred.current, dtype=float).reshape(-1)
    return current_pred, gain


def _check_stiffness(plant: RobotModel, q0: np.ndarray, effects: Effects,
                     armature: np.ndarray, dt: float) -> None:
    """Refuse friction so stiff (damping slope / inertia) that explicit RK4 at dt would blow up."""
    slope = np.zeros(plant.dof)
    for name, params in effects.items():
        if effects.component(name).friction:
            slope += effects.component(name).slope(params)
    inertia = np.diag(plant.mass_matrix(q0)) + armature
    worst = float(np.max(slope / inertia * dt))
    if worst > 2.5:
        raise ValueError(f"plant friction too stiff for {1 / dt:g} Hz (damping slope x dt / inertia = "
                         f"{worst:.1f} > 2.5): add a reflected (rotor) inertia or raise rate_hz")


def run_closed_loop(plant: RobotModel, trajectory: PointToPoint | Fourier, duration: float, *,
                    model: Any = None, kp: float | np.ndarray = DEFAULT_KP,
                    kv: float | np.ndarray = DEFAULT_KV, rate_hz: float = 1000.0,
                    disturbance: ForceSignal | None = None,
                    plant_effects: EffectsLike | None = None,
                    pass_wrench: bool = True, hold: bool = False,
                    law: str = "full") -> ClosedLoopResult:
    """Track ``trajectory`` for ``duration`` [s] with computed-torque control; returns the log.

    Args:
        plant: the simulated arm (never changed: the effects make a new model).
        trajectory: desired motion; the arm starts on it (q_d(0), qd_d(0)).
        model: feed-forward model (DynamicsModel or RobotModel); None = the plant's own rigid-body
            model (with its payload / tilt effects, without friction): exact for rigid-body plants.
        kp, kv: PD gains of Eq. 25 [1/s^2], [1/s] (scalars or (dof,)).
        rate_hz: integration rate [Hz] (>= 1000), RK4 steps of 1 / rate_hz.
        disturbance: external force (base frame) acting on the flange.
        plant_effects: catalogue effects of the plant (see the module doc).
        pass_wrench: give the measured disturbance wrench (tool0) to the feed-forward model.
        hold: digital controller: the command is computed once per step and held (zero-order hold);
            default False evaluates the control law at every RK4 stage (continuous-time law).
        law: ``full``: the model's whole prediction (rigid body, friction, external wrench) at
            (q, qd, u); ``eq24``: only H(q) u + c + g of the model (paper Eq. 24 literally).
    """
    if rate_hz < 1000:
        raise ValueError(f"closed-loop rate must be >= 1000 Hz, got {rate_hz}")
    effects = as_effects(plant_effects, dof=plant.dof)
    for name in effects:
        refusal = effects.component(name).no_plant
        if refusal is not None:
            raise ValueError(refusal)
    dt = 1.0 / rate_hz
    n = int(round(duration * rate_hz))
    if n < 2:
        raise ValueError("duration too short for the closed-loop rate")
    t = np.arange(n) * dt
    t_half = np.arange(2 * n + 1) * (dt / 2)  # desired motion at every RK4 stage time
    des_q, des_qd, des_qdd = trajectory.evaluate(t_half)
    armature = np.zeros(plant.dof)
    for name, params in effects.items():  # reflected inertias (rotor inertia)
        extra = effects.component(name).armature(params)
        armature = armature if extra is None else armature + extra
    plant_fx = fx.modified_model(plant, effects).with_armature(armature)
    ff_current, ff_gain = _feedforward(plant_fx if model is None else model, law)
    gains = effects.in_stage("gain")
    gain_true = gains[-1][0].gain(gains[-1][1]) if gains else plant.drive_gain
    kp_, kv_ = np.broadcast_to(kp, plant.dof).astype(float), np.broadcast_to(kv, plant.dof).astype(float)
    pmodel, pdata, frame = plant_fx.model, plant_fx.data, plant.tool0_id
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    _check_stiffness(plant, des_q[0], effects, armature, dt)
    forces = None if disturbance is None else disturbance.force_base(t_half)  # (2n+1, 3) base

    def command(q: np.ndarray, qd: np.ndarray, h: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(commanded current, torque the model meant, wrench in tool0) at half-step index h."""
        wrench = np.zeros(6)
        if forces is not None:
            wrench[:3] = plant.fk(q).rotation.T @ forces[h]
        u = des_qdd[h] + kp_ * (des_q[h] - q) + kv_ * (des_qd[h] - qd)
        current = ff_current(q, qd, u, wrench if (pass_wrench and disturbance is not None) else None)
        return current, current * (ff_gain if ff_gain is not None else gain_true), wrench

    comps = {name: effects.component(name) for name in effects}
    needs_flow = any(comp.needs_flow and comp.friction for comp in comps.values())
    # stateful friction (memory): its state is held over each step and advanced along the path
    stateful = {name: comp for name, comp in comps.items() if comp.friction and comp.stateful}
    memory = {name: comp.start_state(effects[name]) for name, comp in stateful.items()}

    def accel(q: np.ndarray, qd: np.ndarray, h: int,
              held: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> np.ndarray:
        current, _, _ = held if held is not None else command(q, qd, h)
        u = des_qdd[h] + kp_ * (des_q[h] - q) + kv_ * (des_qd[h] - qd)
        flow = plant.rnea(q, qd, u) if needs_flow else None  # the nominal model (never changed)
        tau = current * gain_true - _friction(effects, TermInputs(plant, q, qd, u, tau_flow=flow,
                                                                  state=memory))
        if forces is not None:
            jac = pin.computeFrameJacobian(pmodel, pdata, q, frame, world)
            tau = tau + jac[:3].T @ forces[h]
        return pin.aba(pmodel, pdata, q, qd, tau)

    dof = plant.dof
    log_q, log_qd = np.empty((n, dof)), np.empty((n, dof))
    log_i, log_tau, log_w = np.empty((n, dof)), np.empty((n, dof)), np.zeros((n, 6))
    q, qd = des_q[0].copy(), des_qd[0].copy()
    start = time.perf_counter()
    for k in range(n):
        h = 2 * k
        log_q[k], log_qd[k] = q, qd
        now = command(q, qd, h)
        log_i[k], log_tau[k], log_w[k] = now[0], now[0] * gain_true, now[2]
        held = now if hold else None
        k1v = accel(q, qd, h, now)
        k2q = qd + 0.5 * dt * k1v
        k2v = accel(q + 0.5 * dt * qd, k2q, h + 1, held)
        k3q = qd + 0.5 * dt * k2v
        k3v = accel(q + 0.5 * dt * k2q, k3q, h + 1, held)
        k4q = qd + dt * k3v
        k4v = accel(q + dt * k3q, k4q, h + 2, held)
        q_next = q + dt / 6 * (qd + 2 * k2q + 2 * k3q + k4q)
        for name, comp in stateful.items():
            memory[name] = comp.advance(memory[name], q, q_next, effects[name])
        q = q_next
        qd = qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    wall = time.perf_counter() - start
    return ClosedLoopResult(t, log_q, log_qd, des_q[::2][:n], des_qd[::2][:n], log_i, log_tau,
                            log_w, wall)
