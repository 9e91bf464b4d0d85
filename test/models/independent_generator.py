"""An independent simulator of a UR arm for the generalisation checks (test and bench code only).

Nothing here calls ``delan_ros.sim`` or the models under test: the arm is built here from the DH
table of ``params/<robot>.yaml`` as its own Pinocchio model, with every link's mass, centre of mass
and inertia *off nominal* and a payload on the flange, and the motor current comes from
Pinocchio's RNEA on that model plus friction laws of this module (viscous, asymmetric Coulomb,
Stribeck), reflected rotor inertia, a drive gain off nominal, J^T F of random contact wrenches at
tool0 (5-30 N, with a lever arm moment) and white current noise.

A run is a smooth random excitation (a sum of sines about a random centre) with a few stops, or
rest-to-rest motion (:func:`point_to_point`: smooth moves between random poses with dwells of
0.3-2 s, some joints holding while others move, as in a pick-and-place cell).

Friction at rest: with ``make_plant(..., bristle=x0)`` the Coulomb + Stribeck part is a stiff
LuGre-like bristle law integrated along the path (:func:`bristle_friction`): the bristle force F_b
relaxes towards sign(v) g(v) (g the Coulomb level of that direction plus the Stribeck excess) over a
path length of about ``x0``, and it keeps its value while the joint stands. So at standstill the
friction is what the joint held when it stopped (the level of the direction it arrived from, at most
the breakaway level F_s), a stuck joint keeps holding while the others move, and it needs about x0
of travel to turn after a reversal. Without ``bristle`` the law is the memoryless
``(level + Stribeck) tanh(v / 2e-3)`` of issue 15 (zero friction at rest).
:func:`generate` returns a :class:`~delan_ros.data.recording.Recording` (with the F/T wrench and
the tool0 pose and twist, as a bag of the estimator's topics has), and the noise-free current, so
that the noise floor (NMSE of the noise alone) is known.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from delan_ros.data.recording import Recording
from delan_ros.robot.params import RobotParams, load_robot_params


@dataclass
class Plant:
    """The true (off-nominal) arm: its Pinocchio model and its drive / friction constants."""

    model: pin.Model
    tool0: int
    gain: np.ndarray  # true current-to-torque gain [N m / A]
    viscous: np.ndarray  # [N m s / rad]
    coulomb_pos: np.ndarray  # Coulomb level for qd > 0 [N m]
    coulomb_neg: np.ndarray  # for qd < 0 [N m]
    stribeck: np.ndarray  # extra breakaway torque at low speed [N m]
    stribeck_velocity: float
    rotor: np.ndarray  # reflected rotor inertia [kg m^2]
    offset: np.ndarray  # current offset [A]
    payload: dict = field(default_factory=dict)
    bristle: float | None = None  # bristle (presliding) length of the LuGre-like law [rad]; None: tanh law


def _dh(d: float, a: float, alpha: float) -> pin.SE3:
    ca, sa = np.cos(alpha), np.sin(alpha)
    return pin.SE3(np.array([[1.0, 0, 0], [0, ca, -sa], [0, sa, ca]]), np.array([a, 0.0, d]))


def _tensor(six: np.ndarray) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = six
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def make_plant(robot: str = "ur10e", seed: int = 0, *, link_error: float = 0.1,
               payload_mass: float = 2.5, friction_scale: float = 1.0,
               bristle: float | None = None) -> Plant:
    """A UR arm off nominal: link masses +-``link_error``, coms shifted, a payload, friction.

    Args:
        link_error: relative error of each link mass and inertia (uniform +-); the coms move by
            up to 2 cm.
        payload_mass: flange payload [kg], its centre of mass a few cm off the flange axis.
        friction_scale: scale of the friction torques (1: about the real UR10e's levels).
        bristle: None: memoryless Coulomb (tanh); a length [rad] (e.g. 3e-4): the stiff LuGre-like
            law of :func:`bristle_friction`, static friction that holds at standstill.
    """
    params: RobotParams = load_robot_params(robot)
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent, placement = 0, pin.SE3.Identity()
    for i, link in enumerate(params.links):
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i}")
        body = _dh(params.dh_d[i], params.dh_a[i], params.dh_alpha[i])
        mass = link.mass * (1 + rng.uniform(-link_error, link_error))
        com = np.asarray(link.com) + rng.uniform(-0.02, 0.02, 3)
        inertia = _tensor(link.inertia) * (1 + rng.uniform(-link_error, link_error))
        model.appendBodyToJoint(joint, body.act(pin.Inertia(mass, com, inertia)), pin.SE3.Identity())
        parent, placement = joint, body
    payload_com = np.array([rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04), rng.uniform(0.03, 0.1)])
    payload_inertia = np.diag([0.004, 0.004, 0.003]) * payload_mass
    if payload_mass > 0:
        model.appendBodyToJoint(parent, placement.act(pin.Inertia(payload_mass, payload_com, payload_inertia)),
                                pin.SE3.Identity())
    tool0 = model.addFrame(pin.Frame("tool0", parent, 0, placement, pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    torque = np.asarray(params.max_torque, dtype=float)
    u = lambda lo, hi: rng.uniform(lo, hi, 6)  # noqa: E731
    coulomb = friction_scale * torque * u(0.03, 0.06)
    return Plant(model=model, tool0=tool0,
                 gain=np.asarray(params.drive_gain, dtype=float) * u(0.93, 1.07),
                 viscous=friction_scale * torque * u(0.02, 0.05), coulomb_pos=coulomb,
                 coulomb_neg=coulomb * u(0.7, 1.3), stribeck=coulomb * u(0.2, 0.5),
                 stribeck_velocity=0.03, rotor=np.array([3.0, 3.0, 1.5, 0.4, 0.4, 0.4]) * u(0.8, 1.2),
                 offset=u(-0.05, 0.05),
                 payload={"mass": payload_mass, "com": payload_com.tolist()}, bristle=bristle)


def friction(plant: Plant, qd: np.ndarray) -> np.ndarray:
    """Joint friction [N m] (N, 6): viscous + asymmetric Coulomb + Stribeck breakaway."""
    level = np.where(qd >= 0, plant.coulomb_pos, plant.coulomb_neg)
    stri = plant.stribeck * np.exp(-(qd / plant.stribeck_velocity) ** 2)
    return plant.viscous * qd + (level + stri) * np.tanh(qd / 2e-3)


def _breakaway(plant: Plant, v: np.ndarray) -> np.ndarray:
    """g(v) (6,) > 0: the Coulomb level of v's direction plus the Stribeck excess at speed |v| [N m]."""
    level = np.where(v >= 0, plant.coulomb_pos, plant.coulomb_neg)
    return level + plant.stribeck * np.exp(-(v / plant.stribeck_velocity) ** 2)


def bristle_friction(plant: Plant, q: np.ndarray, qd: np.ndarray, substeps: int = 10) -> np.ndarray:
    """Friction [N m] (N, 6) of the stiff LuGre-like law: viscous + the bristle force F_b.

    Along the path, dF_b/dq = (sign(dq) g(v) - F_b) / x0 (x0 = ``plant.bristle``; the steady state
    of LuGre, F_b = sign(v) g(v), is reached within a few x0 of travel). Each sample interval is
    split into ``substeps`` with q and qd interpolated linearly, and each sub-step is integrated
    exactly for its travel (F_b <- F_ss + (F_b - F_ss) exp(-|dq| / x0)), so any stiffness is stable.
    With no travel F_b keeps its value: a joint at rest holds the friction it had when it stopped,
    |F_b| <= max g = F_s, whatever the other torques do.
    """
    x0 = float(plant.bristle)
    out = np.empty_like(q)
    fb = np.zeros(q.shape[1])
    out[0] = fb
    frac = (np.arange(substeps) + 0.5) / substeps
    for k in range(1, len(q)):
        dq = (q[k] - q[k - 1]) / substeps
        for f in frac:
            v = qd[k - 1] + f * (qd[k] - qd[k - 1])
            target = np.sign(dq) * _breakaway(plant, v)
            a = np.exp(-np.abs(dq) / x0)
            fb = np.where(dq != 0, target + (fb - target) * a, fb)
        out[k] = fb
    return plant.viscous * qd + out


def point_to_point(rng: np.random.Generator, t: np.ndarray, *, hold: float = 0.4
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd (N, 6) of rest-to-rest motion: quintic moves between random poses, with dwells.

    Starts at rest at a random pose; then, over and over, a move of 0.8-3 s (each joint takes part
    with probability 1 - ``hold``, at least one does; a moving joint goes to a new random pose
    within its range, at most 1.0 rad/s) followed by a dwell of 0.3-2 s where every joint stands.
    """
    centre = np.array([0.0, -1.6, 1.4, -1.4, -1.57, 0.0])
    span = np.array([1.5, 0.7, 0.9, 1.2, 1.2, 1.5])
    q0 = centre + rng.uniform(-1, 1, 6) * span
    q, qd, qdd = np.tile(q0, (len(t), 1)), np.zeros((len(t), 6)), np.zeros((len(t), 6))
    now = t[0] + rng.uniform(0.3, 2.0)
    while now < t[-1]:
        moving = rng.uniform(size=6) > hold
        moving[rng.integers(6)] = True
        goal = np.where(moving, centre + rng.uniform(-1, 1, 6) * span, q0)
        delta = goal - q0
        duration = max(rng.uniform(0.8, 3.0), 1.875 * np.abs(delta).max() / 1.0)
        s = np.clip((t - now) / duration, 0.0, 1.0)[:, None]
        inside = ((t >= now) & (t <= now + duration))[:, None]
        shape = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        q = np.where(t[:, None] >= now, q0 + delta * shape, q)
        qd = np.where(inside, delta * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / duration, qd)
        qdd = np.where(inside, delta * (60 * s - 180 * s ** 2 + 120 * s ** 3) / duration ** 2, qdd)
        q0 = goal
        now += duration + rng.uniform(0.3, 2.0)
    return q, qd, qdd


def excitation(rng: np.random.Generator, t: np.ndarray, *, stops: int = 3
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd (N, 6): five random sines per joint about a random centre, with smooth stops."""
    centre = np.array([0.0, -1.6, 1.4, -1.4, -1.57, 0.0]) + rng.uniform(-0.8, 0.8, 6)
    amp_total = np.array([1.2, 0.6, 0.8, 1.0, 1.0, 1.3])
    w = 2 * np.pi * rng.uniform(0.04, 0.35, (5, 6))
    a = rng.dirichlet(np.ones(5), 6).T * amp_total * rng.uniform(0.6, 1.0, 6)
    a = a / np.maximum(1.0, (a * w).sum(0) / 1.2)  # joint speed <= 1.2 rad/s
    ph = rng.uniform(0, 2 * np.pi, (5, 6))
    # time warp s(t) with ds/dt going smoothly to 0 at a few stops: the arm halts and restarts
    rate = np.ones_like(t)
    for tc in rng.uniform(t[0] + 5, t[-1] - 5, stops):
        rate *= 1 - np.exp(-((t - tc) / 1.0) ** 4)
    dt = t[1] - t[0]
    s = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
    ds, dds = rate, np.gradient(rate, dt)
    arg = w[None] * s[:, None, None] + ph[None]
    qs = (a * np.sin(arg)).sum(1)
    dqs = (a * w * np.cos(arg)).sum(1)
    ddqs = (-a * w ** 2 * np.sin(arg)).sum(1)
    q = centre + qs
    qd = dqs * ds[:, None]
    qdd = ddqs * ds[:, None] ** 2 + dqs * dds[:, None]
    return q, qd, qdd


def contact_wrench(rng: np.random.Generator, t: np.ndarray, *, low: float = 5.0, high: float = 30.0,
                   episodes_per_minute: float = 6.0) -> np.ndarray:
    """Environment wrench on the flange in tool0 (N, 6): smooth contact episodes of 5-30 N.

    Each episode (1-4 s) ramps a force of random direction and magnitude in [low, high] up and down
    (raised cosine) at a contact point up to 8 cm from the flange centre (moment r x F).
    """
    out = np.zeros((len(t), 6))
    n = max(1, int(episodes_per_minute * (t[-1] - t[0]) / 60))
    busy_until = -np.inf
    for start in np.sort(rng.uniform(t[0], t[-1] - 4, n)):
        width = rng.uniform(1.0, 4.0)
        if start < busy_until:  # one contact at a time
            continue
        busy_until = start + width
        x = np.clip((t - start) / width, 0, 1)
        shape = 0.5 * (1 - np.cos(2 * np.pi * x)) * ((t >= start) & (t <= start + width))
        d = rng.normal(size=3)
        force = rng.uniform(low, high) * d / np.linalg.norm(d)
        r = np.array([*rng.uniform(-0.08, 0.08, 2), rng.uniform(0.0, 0.1)])
        out[:, :3] += shape[:, None] * force
        out[:, 3:] += shape[:, None] * np.cross(r, force)
    return out


@dataclass
class Run:
    """One generated run: the recording (what a bag holds) and the noise-free truth."""

    recording: Recording
    current_true: np.ndarray  # (N, 6) [A] without noise
    noise_std: np.ndarray  # (6,) [A]


def generate(plant: Plant, seconds: float, seed: int, *, rate: float = 100.0,
             force_scale: float = 1.0, noise: float = 0.05, trajectory_seed: int | None = None,
             wrench_seed: int | None = None, trajectory: str = "sines") -> Run:
    """Simulate one run of ``seconds`` at ``rate`` Hz.

    Args:
        seed: default seed of the trajectory, contacts and noise.
        force_scale: multiplies the contact wrenches (1: 5-30 N).
        noise: white current noise, relative to each joint's noise-free current std.
        trajectory_seed, wrench_seed: override the trajectory / contact seed (same motion, other
            forces, or the reverse).
        trajectory: "sines" (:func:`excitation`) or "ptp" (:func:`point_to_point`).
    """
    t = np.arange(0.0, seconds, 1.0 / rate)
    motion = {"sines": excitation, "ptp": point_to_point}
    if trajectory not in motion:
        raise ValueError(f"trajectory must be one of {sorted(motion)}, got {trajectory!r}")
    q, qd, qdd = motion[trajectory](np.random.default_rng(seed if trajectory_seed is None else trajectory_seed), t)
    wrench = force_scale * contact_wrench(np.random.default_rng(
        (seed if wrench_seed is None else wrench_seed) + 1000), t)
    model, data = plant.model, plant.model.createData()
    tau = np.empty_like(q)
    pose, twist = np.empty((len(t), 7)), np.empty((len(t), 6))
    for k in range(len(t)):
        tau_rb = pin.rnea(model, data, q[k], qd[k], qdd[k])
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        J_local = pin.getFrameJacobian(model, data, plant.tool0, pin.ReferenceFrame.LOCAL)
        tau[k] = tau_rb - J_local.T @ wrench[k]  # the motors work against the environment
        oMf = data.oMf[plant.tool0]
        quat = pin.Quaternion(oMf.rotation)
        pose[k] = [*oMf.translation, quat.x, quat.y, quat.z, quat.w]
        J_world = pin.getFrameJacobian(model, data, plant.tool0, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        twist[k] = J_world @ qd[k]
    tau += (friction(plant, qd) if plant.bristle is None else bristle_friction(plant, q, qd)) + plant.rotor * qdd
    current = tau / plant.gain + plant.offset
    rng = np.random.default_rng(seed + 2000)
    std = noise * current.std(0)
    measured = current + rng.normal(0.0, 1.0, current.shape) * std
    stamps = (t * 1e9).astype(np.int64) + 1_000_000_000
    rec = Recording(stamps=stamps, q=q, qd=qd, current=measured, wrench=wrench, tcp_pose=pose,
                    tcp_twist=twist, meta={"source": f"independent_seed{seed}", "robot": "ur10e"})
    return Run(recording=rec, current_true=current, noise_std=std)
