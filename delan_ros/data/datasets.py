"""Training arrays from recordings: accelerations, resampling, kinematics, splits by trajectory.

Joint accelerations are not measured: ``qdd`` is the central difference (``numpy.gradient`` on the
real stamps, second order inside, first order at the ends) of the joint velocities after a
zero-phase Butterworth low-pass (``scipy.signal.filtfilt``, order 2 run forwards and backwards, i.e.
4th-order magnitude and no phase lag; default cutoff 10 Hz, well above the excitation content of
the identification runs (< 3 Hz) and below the 50 Hz Nyquist limit of the 100 Hz logs). The
filter is applied at the recording's own rate, before any resampling. Optional resampling (the
paper trains at 50 Hz) interpolates every signal linearly onto a uniform grid.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from delan_ros.data.recording import Recording, RecordingError
from delan_ros.robot.params import KNOWN_ROBOTS, RobotParams, as_robot_params
from delan_ros.robot.plausibility import (MIN_SAMPLES, ImplausibleRobotError, RobotMismatchError,
                                          better_fitting_robot, robot_name)

if TYPE_CHECKING:
    from delan_ros.data.wrench_frame import WrenchFrames

log = logging.getLogger(__name__)

DEFAULT_CUTOFF_HZ = 10.0
DEFAULT_ORDER = 2
SPLIT_NAMES = ("train", "test_same", "test_ptp", "payload", "contact")
_PAYLOAD = ("ur-20_01_13-load_2600.csv", "ur-20_01_31-load.csv", "ur-20_02_19_14harm50secLoad.csv",
            "ur-20_02_19_15harm50secLoad.csv")
_TEST_SAME = ("ur-20_02_19_14harm50sec.csv", "ur-20_02_19_15harm50sec.csv")
_TEST_PTP = ("ur-20_01_17-ptp_10_points.csv",)


@dataclass
class Dataset:
    """Samples of one or more trajectories, float64 arrays, joints in CONTRACT order.

    Attributes:
        q, qd, qdd, current: (N, 6) [rad], [rad/s], [rad/s^2], [A].
        wrench: (N, 6) environment wrench on the flange in tool0 (zeros where not measured).
        has_wrench: True when some recording had a wrench (see ``wrench_valid`` per sample).
        tcp_pose: (N, 7) [x, y, z, qx, qy, qz, qw] tool0 in base, or None.
        tcp_twist: (N, 6) tool0 linear / angular velocity in base, or None.
        pose_zyx: (N, 6) the paper's x = [p, roll, pitch, yaw] (angles unwrapped per trajectory).
        trajectory: (N,) index of the source recording; sources: their names.
        kinematics_source: "measured" (tcp_pose/tcp_twist topics) or "model" (FK and J(q) qd).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    current: np.ndarray
    wrench: np.ndarray
    has_wrench: bool
    tcp_pose: np.ndarray | None
    tcp_twist: np.ndarray | None
    pose_zyx: np.ndarray | None
    trajectory: np.ndarray
    sources: list[str]
    robot: str
    rate_hz: float
    kinematics_source: str = "model"
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (N,) [s] since each trajectory start
    wrench_valid: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    filter: dict[str, float] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_trajectories(self) -> int:
        return int(np.unique(self.trajectory).size)

    def subset(self, mask: np.ndarray) -> "Dataset":
        """The samples selected by a boolean mask or an index array (trajectory ids kept)."""
        sel = np.asarray(mask)
        if sel.dtype == bool and sel.shape != (len(self),):
            raise ValueError(f"mask has shape {sel.shape}, expected ({len(self)},)")
        changes = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == len(self):
                changes[f.name] = value[sel]
        return replace(self, **changes)


def _lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float, order: int) -> np.ndarray:
    from scipy.signal import butter, filtfilt

    nyquist = 0.5 * rate_hz
    if cutoff_hz >= 0.95 * nyquist:
        log.warning("cutoff %.1f Hz >= 0.95 Nyquist (%.1f Hz): velocities not filtered", cutoff_hz,
                    nyquist)
        return x.copy()
    b, a = butter(order, cutoff_hz / nyquist)
    padlen = 3 * max(len(a), len(b))
    if x.shape[0] <= padlen:
        raise RecordingError(f"{x.shape[0]} samples are too few to filter (need > {padlen})")
    return filtfilt(b, a, x, axis=0)


def joint_accelerations(stamps: np.ndarray, qd: np.ndarray, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                        order: int = DEFAULT_ORDER) -> np.ndarray:
    """qdd [rad/s^2] from qd: zero-phase Butterworth low-pass, then central differences.

    Jittered stamps: qd is first interpolated onto a uniform grid at the median step (the filter
    assumes uniform sampling), filtered and differentiated there, and qdd interpolated back.

    Args:
        stamps: (N,) int64 [ns], strictly increasing (jitter allowed).
        qd: (N, dof) [rad/s].
        cutoff_hz, order: Butterworth cutoff [Hz] and order (run twice by filtfilt).
    """
    t = (stamps - stamps[0]) * 1e-9
    step = float(np.median(np.diff(t)))
    uniform = np.arange(0.0, t[-1] + 0.5 * step, step)
    uniform = uniform[uniform <= t[-1]] if uniform[-1] > t[-1] else uniform
    qd_u = _interp(uniform, t, qd) if uniform.shape != t.shape or not np.allclose(uniform, t) else qd
    qdd_u = np.gradient(_lowpass(qd_u, 1.0 / step, cutoff_hz, order), step, axis=0)
    return qdd_u if qd_u is qd else _interp(t, uniform, qdd_u)


def _interp(t_new: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_new, t, x[:, k]) for k in range(x.shape[1])], axis=1)


def _zyx(rot: np.ndarray) -> np.ndarray:
    from delan_ros.robot.model import rotation_to_zyx

    return np.unwrap(rotation_to_zyx(np.moveaxis(rot, 0, -1)).T, axis=0)


def dataset_from_recordings(recs: Sequence[Recording], *, robot: RobotParams | str | Path | None = None,
                            resample_hz: float | None = None, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                            order: int = DEFAULT_ORDER, kinematics: bool = True) -> Dataset:
    """Concatenate recordings into a :class:`Dataset` (accelerations, optional resampling).

    Args:
        recs: recordings of one robot (each one trajectory).
        robot: robot params (or a name / params YAML; default ``meta['robot']`` of the first, else
            ur10e).
        resample_hz: uniform output rate [Hz] (None: keep the recorded samples).
        cutoff_hz, order: the velocity low-pass before differentiation.
        kinematics: fill tcp_pose / tcp_twist / pose_zyx (measured when every recording has them,
            else from the robot model for all, so the whole set has one source).
    """
    if not recs:
        raise ValueError("no recordings")
    robot = robot or recs[0].meta.get("robot") or "ur10e"
    robot_name = robot.name if isinstance(robot, RobotParams) else str(robot)
    measured = all(r.tcp_pose is not None and r.tcp_twist is not None for r in recs)
    model = None
    if kinematics and not measured:
        from delan_ros.robot.model import RobotModel

        model = RobotModel(as_robot_params(robot))
    parts: dict[str, list[np.ndarray]] = {k: [] for k in (
        "q", "qd", "qdd", "current", "wrench", "wrench_valid", "tcp_pose", "tcp_twist", "pose_zyx",
        "trajectory", "t")}
    rates = []
    for index, rec in enumerate(recs):
        rec.validate()
        if len(rec) < 2:
            raise RecordingError(f"{rec.meta.get('source', index)}: fewer than 2 samples")
        t = (rec.stamps - rec.stamps[0]) * 1e-9
        qdd = joint_accelerations(rec.stamps, rec.qd, cutoff_hz=cutoff_hz, order=order)
        wrench = rec.wrench if rec.wrench is not None else np.zeros((len(rec), 6))
        sig = {"q": rec.q, "qd": rec.qd, "qdd": qdd, "current": rec.current, "wrench": wrench}
        if kinematics and measured:
            sig["tcp_pose"], sig["tcp_twist"] = rec.tcp_pose, rec.tcp_twist  # type: ignore[assignment]
        if resample_hz:
            t_new = np.arange(0.0, t[-1] + 1e-12, 1.0 / resample_hz)
            sig = {k: _interp(t_new, t, v) for k, v in sig.items()}
            if "tcp_pose" in sig:
                quat = sig["tcp_pose"][:, 3:]
                sig["tcp_pose"][:, 3:] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
            t = t_new
            rates.append(float(resample_hz))
        else:
            rates.append(rec.rate_hz)
        n = t.shape[0]
        if kinematics:
            from delan_ros.data.frames import matrix_to_quaternion, quaternion_to_matrix

            if measured:
                rot = quaternion_to_matrix(sig["tcp_pose"][:, 3:])
                pos = sig["tcp_pose"][:, :3]
            else:
                if model is None:  # loaded above whenever kinematics are computed from the model
                    raise RuntimeError("model kinematics without a robot model")
                tool0 = model.pose_batch(sig["q"])
                pos, rot = tool0.position, tool0.rotation
                jac = model.jacobian_batch(sig["q"])
                sig["tcp_twist"] = np.einsum("nij,nj->ni", jac, sig["qd"])
                sig["tcp_pose"] = np.concatenate([pos, matrix_to_quaternion(rot)], axis=1)
            sig["pose_zyx"] = np.concatenate([pos, _zyx(rot)], axis=1)
        for k, v in sig.items():
            parts[k].append(np.asarray(v, dtype=np.float64))
        parts["wrench_valid"].append(np.full(n, rec.wrench is not None))
        parts["trajectory"].append(np.full(n, index, dtype=np.int64))
        parts["t"].append(t)
    if len({round(r, 3) for r in rates}) > 1:
        log.warning("recordings have different rates %s Hz", sorted(set(rates)))

    def cat(key: str) -> np.ndarray | None:
        return np.concatenate(parts[key]) if parts[key] else None

    return Dataset(
        q=cat("q"), qd=cat("qd"), qdd=cat("qdd"), current=cat("current"),  # type: ignore[arg-type]
        wrench=cat("wrench"), has_wrench=any(r.wrench is not None for r in recs),  # type: ignore[arg-type]
        tcp_pose=cat("tcp_pose"), tcp_twist=cat("tcp_twist"), pose_zyx=cat("pose_zyx"),
        trajectory=cat("trajectory"),  # type: ignore[arg-type]
        sources=[str(r.meta.get("source", f"recording {i}")) for i, r in enumerate(recs)],
        robot=robot_name, rate_hz=float(np.median(rates)),
        kinematics_source="measured" if measured else "model", t=cat("t"),  # type: ignore[arg-type]
        wrench_valid=cat("wrench_valid"),  # type: ignore[arg-type]
        filter={"cutoff_hz": cutoff_hz, "order": order})


def load_recordings(paths: Sequence[str | Path], robot: RobotParams | str | Path,
                    topics: Mapping[str, str] | None = None,
                    frames: WrenchFrames | None = None) -> list[Recording]:
    """Recordings from bags (read_bag; ``topics``: its remapping; the wrench brought into tool0 by
    its frame_id with ``frames``, :func:`~delan_ros.data.bag_wrench.wrench_in_tool0`) or CSV logs
    of shared/data (import_csv; its report logged, as a warning when rows were dropped)."""
    from delan_ros.data.bag_wrench import wrench_in_tool0
    from delan_ros.data.bags import read_bag
    from delan_ros.data.importers import import_csv

    recs = []
    for path in paths:
        path = Path(path)
        if path.suffix == ".csv":
            rec, report = import_csv(path, robot)
            if report.dropped_count:  # said as `delan import` says it (the same summary)
                log.warning("WARNING: %s", report.summary())
            else:
                log.info("%s", report.summary())
        else:
            rec = read_bag(path, robot, topics=topics)
        check_recording_robot(rec, robot, path)  # raises on another robot (recorded or fitted)
        rec.meta.setdefault("robot", robot.name if isinstance(robot, RobotParams) else str(robot))
        rec, warning = wrench_in_tool0(rec, frames, topics=topics, robot=robot)
        if warning:
            log.warning("WARNING: %s", warning)
        recs.append(rec)
    return recs


def load_dataset(paths: Sequence[str | Path], robot: RobotParams | str | Path, *, resample_hz: float | None = None,
                 cutoff_hz: float = DEFAULT_CUTOFF_HZ, order: int = DEFAULT_ORDER,
                 kinematics: bool = True, topics: Mapping[str, str] | None = None,
                 frames: WrenchFrames | None = None) -> Dataset:
    """:func:`dataset_from_recordings` of bags or CSV logs (one trajectory per path); ``robot``: its
    params (resolved at the edge; a name or params YAML is loaded here, once for all paths)."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    robot = as_robot_params(robot)
    return dataset_from_recordings(load_recordings(paths, robot, topics, frames), robot=robot,
                                   resample_hz=resample_hz, cutoff_hz=cutoff_hz, order=order,
                                   kinematics=kinematics)


def split_by_trajectory(ds: Dataset, fractions: Sequence[float], seed: int = 0) -> list[Dataset]:
    """Split whole trajectories at random into parts of the given fractions (of trajectories).

    Raises:
        ValueError: fractions not positive / not summing to 1, or fewer trajectories than parts.
    """
    frac = np.asarray(fractions, dtype=float)
    if frac.ndim != 1 or frac.size == 0 or np.any(frac <= 0) or abs(frac.sum() - 1) > 1e-6:
        raise ValueError(f"fractions must be positive and sum to 1, got {list(fractions)}")
    ids = np.unique(ds.trajectory)
    if ids.size < frac.size:
        raise ValueError(f"{ids.size} trajectories cannot fill {frac.size} parts")
    order = np.random.default_rng(seed).permutation(ids)
    counts = np.maximum(1, np.floor(frac * ids.size + 1e-9).astype(int))
    while counts.sum() > ids.size:
        counts[np.argmax(counts)] -= 1
    counts[np.argmax(frac)] += ids.size - counts.sum()
    bounds = np.concatenate([[0], np.cumsum(counts)])
    return [ds.subset(np.isin(ds.trajectory, order[bounds[i]:bounds[i + 1]]))
            for i in range(frac.size)]


def _ur10e_root(root: str | Path) -> Path:
    root = Path(root)
    for candidate in (root, root / "ur10e_real", root / "data" / "ur10e_real"):
        if (candidate / "identification_data").is_dir():
            return candidate
    raise FileNotFoundError(f"no ur10e_real dataset (identification_data/) under {root}")


def standard_split(name: str, root: str | Path) -> list[Path]:
    """Files of a standard split of shared/data/ur10e_real/README.md.

    Args:
        name: train, test_same, test_ptp, payload or contact.
        root: the ur10e_real folder (or shared/ or shared/data/ above it).
    """
    base = _ur10e_root(root)
    ident = base / "identification_data"
    if name == "train":
        files = sorted(p for p in ident.glob("*.csv") if p.name not in _PAYLOAD + _TEST_SAME)
    elif name == "test_same":
        files = [ident / f for f in _TEST_SAME]
    elif name == "payload":
        files = [ident / f for f in _PAYLOAD]
    elif name == "test_ptp":
        files = [base / "validation_data" / f for f in _TEST_PTP]
    elif name == "contact":
        files = sorted((base / "collision").glob("*.csv"))
    else:
        raise ValueError(f"unknown split '{name}': expected one of {', '.join(SPLIT_NAMES)}")
    missing = [str(p) for p in files if not p.exists()]
    if missing or not files:
        raise FileNotFoundError(f"split '{name}': missing files {missing or 'all'}")
    return files


def check_recording_robot(rec: Any, robot: RobotParams | str | Path, source: str | Path = "") -> None:
    """Refuse a recording of another robot type: recorded in the bag, or (for a bag that does not
    record its type) the one its currents clearly fit
    (:func:`~delan_ros.robot.plausibility.better_fitting_robot`).

    Raises:
        RobotMismatchError: the bag's metadata names another robot than ``robot``.
        ImplausibleRobotError: no recorded type, and the currents clearly fit another one.
    """
    stated = robot_name(robot)
    recorded = rec.bag_metadata.get("robot")
    where = source or rec.meta.get("source", "the bag")
    if stated not in KNOWN_ROBOTS:  # a user's own params file: nothing to compare with
        return None
    if recorded is not None:
        if recorded != stated:
            raise RobotMismatchError(f"{where} was recorded on a {recorded}, but the model / --robot is "
                                     f"{stated}: use a {recorded} model (or --robot {recorded})")
        return None
    if rec.meta.get("current_source") == "none" or len(rec) < MIN_SAMPLES:
        return None
    found = better_fitting_robot(rec.q, rec.qd, rec.current, stated, _accelerations(rec))
    if found:
        raise ImplausibleRobotError(f"{where}: {found.warning}: use a model of the robot the bag "
                                    f"is from ({found.robots})")
    return None


def _accelerations(rec: Any) -> np.ndarray | None:
    """qdd of a recording (:func:`joint_accelerations`); None when its
    stamps are too few or irregular to filter."""
    try:
        return joint_accelerations(rec.stamps, rec.qd)
    except (ValueError, ArithmeticError):
        return None
