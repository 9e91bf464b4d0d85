"""Small datasets simulated from the nominal model (RobotModel.rnea_batch), for the model tests."""

from __future__ import annotations

import numpy as np

from delan_ros.data.datasets import Dataset
from delan_ros.robot import RobotModel

VISCOUS = np.array([8.0, 8.0, 5.0, 1.5, 1.5, 1.5])  # [N m s/rad]
COULOMB = np.array([10.0, 10.0, 6.0, 2.0, 2.0, 2.0])  # [N m], the T_dir level


def fourier_trajectory(rng: np.random.Generator, t: np.ndarray, amp: float = 0.8
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd (N, 6) of a random 3-harmonic excitation about a random configuration."""
    q0 = rng.uniform(-0.5, 0.5, 6) + np.array([0, -1.57, 1.2, -1.57, 0, 0])
    w = 2 * np.pi * rng.uniform(0.1, 0.4, (3, 6))
    a = rng.normal(0, amp / 3, (3, 6))
    ph = rng.uniform(0, 2 * np.pi, (3, 6))
    arg = w[None] * t[:, None, None] + ph[None]
    q = q0 + (a * np.sin(arg)).sum(1)
    qd = (a * w * np.cos(arg)).sum(1)
    qdd = (-a * w ** 2 * np.sin(arg)).sum(1)
    return q, qd, qdd


def nominal_dataset(robot: RobotModel, n_traj: int, *, seconds: float = 6.0, rate: float = 50.0,
                    seed: int = 0, wrench_scale: float = 0.0, noise: float = 0.0,
                    friction: bool = False) -> Dataset:
    """Currents = (RNEA - J^T F + viscous friction [+ Coulomb]) / drive gain of random excitation runs.

    Args:
        friction: also add asymmetric Coulomb friction (:data:`COULOMB`; T_rev = 0.6 T_dir).
        wrench_scale: std of a slowly varying random environment wrench on the flange [N, N m/10].
        noise: std of white current noise [A].
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / rate)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("q", "qd", "qdd", "i", "w", "pose", "tw", "tr")}
    for k in range(n_traj):
        q, qd, qdd = fourier_trajectory(rng, t)
        w = np.zeros((len(t), 6))
        if wrench_scale > 0:
            f = 2 * np.pi * rng.uniform(0.2, 0.6, 6)
            w = wrench_scale * np.sin(f * t[:, None] + rng.uniform(0, 6, 6)) * np.array([1, 1, 1, .1, .1, .1])
        tau = robot.rnea_batch(q, qd, qdd, w if wrench_scale > 0 else None) + VISCOUS * qd
        if friction:
            rb = robot.rnea_batch(q, qd, qdd)
            level = np.where(qd * rb >= 0, COULOMB, 0.6 * COULOMB)  # T_dir, T_rev
            tau = tau + level * np.tanh(qd / 0.02)
        cur = robot.current(tau) + rng.normal(0, noise, tau.shape) if noise else robot.current(tau)
        tool0 = robot.pose_batch(q)
        pos, rot = tool0.position, tool0.rotation
        quat = np.array([_quat(r) for r in rot])
        parts["q"].append(q); parts["qd"].append(qd); parts["qdd"].append(qdd); parts["i"].append(cur)
        parts["w"].append(w); parts["pose"].append(np.concatenate([pos, quat], 1))
        parts["tw"].append(np.einsum("nij,nj->ni", robot.jacobian_batch(q), qd))
        parts["tr"].append(np.full(len(t), k))
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return Dataset(q=cat["q"], qd=cat["qd"], qdd=cat["qdd"], current=cat["i"], wrench=cat["w"],
                   has_wrench=wrench_scale > 0, tcp_pose=cat["pose"], tcp_twist=cat["tw"],
                   pose_zyx=None, trajectory=cat["tr"].astype(np.int64),
                   sources=[f"sim{k}" for k in range(n_traj)], robot=robot.name, rate_hz=rate,
                   kinematics_source="measured", t=np.tile(t, n_traj),
                   wrench_valid=np.full(len(cat["q"]), wrench_scale > 0))


def _quat(rot: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    c = pin.Quaternion(rot).coeffs()
    return c if c[3] >= 0 else -c
