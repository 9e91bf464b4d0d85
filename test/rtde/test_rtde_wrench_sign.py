"""The wrench sign against real contact data (../shared/data/ur5e_ft_real, UR5e, ur_rtde recorder).

CONTRACT: tau_motor = M qdd + c + g - J^T F with F the wrench of the environment on the flange, so
during contact the current residual (measured - model) must follow -J^T F / drive_gain, with F the
bridge's conversion of actual_TCP_force (base frame, about the TCP -> tool0, about tool0; the TCP
offset of the recordings' tool, ~0.17 m along tool0 z, is estimated from FK vs actual_TCP_pose).
Recordings where the controller tracks its own target (admittance guiding) are used; in the
freedrive recording the target current equals the measured one and the motors assist the push, so
it says nothing about the sign and is left out (docs/rtde.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from delan_ros.robot import load_robot
from delan_ros.rtde import convert

UR5E = Path(__file__).parent / "data" / "ur5e_kinematics.yaml"


def _load(path: Path) -> dict[str, np.ndarray]:
    header = path.open().readline().strip().split(",")
    data = np.genfromtxt(path, delimiter=",", skip_header=1)
    data = data[np.isfinite(data).all(axis=1)]

    def col(name: str, width: int = 6) -> np.ndarray:
        i = header.index(name + "_0")
        return data[:, i:i + width]
    out = {n: col(n) for n in ("actual_q", "actual_current", "target_current", "actual_TCP_force",
                               "actual_TCP_pose")}
    out["payload"] = data[:, header.index("payload")]
    out["payload_cog"] = col("payload_cog", 3)
    return out


def _correlations(residual: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    return np.array([np.corrcoef(residual[:, j], predicted[:, j])[0, 1] for j in range(6)])


def test_contact_currents_follow_minus_jt_f(shared_dir: Path) -> None:
    folder = shared_dir / "data" / "ur5e_ft_real"
    if not folder.is_dir():
        pytest.skip("../shared/data/ur5e_ft_real is not present")
    arm = load_robot(UR5E)
    gain = arm.params.drive_gain
    used = 0
    for path in sorted(folder.glob("*.csv")):
        d = _load(path)
        q, pose = d["actual_q"], d["actual_TCP_pose"]
        tracking = np.median(np.std(d["actual_current"] - d["target_current"], axis=0)
                             / np.std(d["actual_current"], axis=0)) > 0.2
        if not tracking:
            continue  # freedrive: target current = measured current
        used += 1
        robot = arm.with_payload(float(d["payload"][0]), d["payload_cog"][0])
        tool0 = robot.pose_batch(q)
        pos, rot = tool0.position, tool0.rotation
        tcp_rot = Rotation.from_rotvec(pose[:, 3:]).as_matrix()
        offset = np.r_[np.median(np.einsum("nji,nj->ni", rot, pose[:, :3] - pos), axis=0),
                       Rotation.from_matrix(np.einsum("nji,njk->nik", rot, tcp_rot)).mean().as_rotvec()]
        wrench = convert.tool0_wrench(d["actual_TCP_force"], pose, offset)
        contact = np.linalg.norm(wrench[:, :3], axis=1) > 5.0
        assert contact.sum() > 500
        jt_f = robot.wrench_torque_batch(q[contact], wrench[contact]) / gain
        # the controller's own model current for the motion it commands (payload included)
        res_ctrl = (d["actual_current"] - d["target_current"])[contact]
        keep = _correlations(res_ctrl, -jt_f)  # CONTRACT sign and conversion
        assert np.all(keep > 0.25), (path.name, keep)
        # conventions a bridge could plausibly get wrong explain the residual clearly worse
        # (measured: keep 0.70 / 0.65, base axes -0.41 / 0.08, reversed moment -0.06 / -0.12)
        alternatives = {
            "force left in base axes": d["actual_TCP_force"],
            "moment with the opposite sign": wrench * np.r_[1.0, 1.0, 1.0, -1.0, -1.0, -1.0]}
        for label, alt in alternatives.items():
            other = _correlations(res_ctrl, -robot.wrench_torque_batch(q[contact], alt[contact])
                                  / gain)
            assert other.mean() < keep.mean() - 0.4, (path.name, label, other, keep)
        # the nominal model (gravity + payload; slow motion) on the joints it models well enough:
        # the base (no gravity torque) and the wrists; shoulder / elbow are dominated by the
        # placeholder UR5e inertial parameters' gravity error
        res_nom = d["actual_current"][contact] - robot.gravity_batch(q[contact]) / gain
        nominal = _correlations(res_nom, -jt_f)[[0, 3, 4, 5]]
        assert np.all(nominal > 0.0) and nominal.mean() > 0.4, (path.name, nominal)
    assert used >= 2
