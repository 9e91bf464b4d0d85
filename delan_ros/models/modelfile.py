"""Model files (``delan train``): hyper-parameters + state_dict + identity (robot, joints), metrics, data summary."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any, Sequence

import torch

from delan_ros.data.outputs import staged
from delan_ros.models.registry import MODEL_VERSION, get_spec
from delan_ros.models.trained import TrainedModel
from delan_ros.models.zoo import ModelConfig, Normalisation, ZooModel
from delan_ros.robot.model import RobotModel
from delan_ros.robot.params import RobotParams, load_robot_params, params_from_dict

FORMAT = "delan_ros.model"


def save_model(path: str | Path, model: TrainedModel, *, gear_ratio: Sequence[float],
               max_torque: Sequence[float], drive_gain: Sequence[float]) -> Path:
    """Write a trained model file (.pt) that :func:`load_checkpoint_model` reads back."""
    net = model.net
    meta = model.meta
    payload: dict[str, Any] = {
        "format": FORMAT, "version": MODEL_VERSION, "model": net.spec.name,
        "robot": model.robot, "joint_names": list(model.joint_names),
        "robot_params": {"gear_ratio": [float(x) for x in gear_ratio],
                         "drive_gain": [float(x) for x in drive_gain],
                         "max_torque": [float(x) for x in max_torque]},
        "robot_raw": dict(model.robot_model.params.raw) if model.robot_model is not None else None,
        "model_config": net.config.to_dict(), "normalisation": vars(net.norm),
        "train_config": meta.get("train_config", {}), "data": meta.get("data", {}),
        "metrics": meta.get("metrics", {}),
        "residual_spread": meta.get("residual_spread"),  # delan calibrate (estimation/calibrate.py)
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()},
    }
    path = Path(path)
    with staged(path) as tmp:
        torch.save(payload, tmp)
    return path


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw model-file dictionary; ValueError when it is not a delan_ros model file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model file {path}")
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001 - any unpickling problem is a bad file
        raise ValueError(f"not a delan model file: {path} ({_reason(error)})") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise ValueError(f"not a delan model file: {path} (no '{FORMAT}' header)")
    missing = [k for k in ("model", "robot", "joint_names", "robot_params", "model_config",
                           "normalisation", "state_dict") if k not in raw]
    if missing:
        raise ValueError(f"not a delan model file: {path} (lacks {', '.join(missing)})")
    if int(raw.get("version", -1)) > MODEL_VERSION:
        raise ValueError(f"{path}: model version {raw['version']} is newer than this code "
                         f"({MODEL_VERSION})")
    return raw


def _reason(error: Exception) -> str:
    """One short line for torch's load error (not its weights_only advice)."""
    text = str(error)
    if not text.strip() or isinstance(error, EOFError):
        return "empty or truncated"
    if "Weights only load failed" in text:
        return "holds pickled objects, not a model's tensors"
    if "zip archive" in text or "central directory" in text:
        return "truncated or not a torch archive"
    return text.strip().splitlines()[0][:120]


def non_finite(raw: dict[str, Any]) -> str | None:
    """What in a model file is not a finite number (weights, normalisation, drive), or None."""
    for name, tensor in raw["state_dict"].items():
        if torch.is_tensor(tensor) and tensor.is_floating_point():
            bad = int((~torch.isfinite(tensor)).sum())
            if bad:
                return f"{bad} non-finite value(s) (NaN/inf) in weight '{name}'"
    for group in ("normalisation", "robot_params"):
        for key, value in (raw.get(group) or {}).items():
            try:
                values = torch.as_tensor(value, dtype=torch.float64)
            except (TypeError, ValueError, RuntimeError):
                return f"{group} '{key}' is not numbers ({value!r:.60})"
            if not bool(torch.isfinite(values).all()):
                return f"non-finite value(s) (NaN/inf) in {group} '{key}'"
    return None


def _robot_name(robot: RobotParams | str | Path) -> str:
    if isinstance(robot, RobotParams):
        return robot.name
    text = str(robot)
    if text.endswith((".yaml", ".yml")):
        return load_robot_params(robot).name
    return text


def load_checkpoint_model(path: str | Path, robot: RobotParams | str | Path | None = None,
                          joint_names: Sequence[str] | None = None) -> TrainedModel:
    """Rebuild a :class:`TrainedModel` from a model file.

    Raises:
        ValueError: not a model file, trained for another robot, or a different joint set.
    """
    raw = read_checkpoint(path)
    if robot is not None and _robot_name(robot) != raw["robot"]:
        raise ValueError(f"model {path} was trained for robot '{raw['robot']}', not "
                         f"'{_robot_name(robot)}'")
    names = tuple(raw["joint_names"])
    if joint_names is not None and tuple(joint_names) != names:
        raise ValueError(f"model {path} expects joints {list(names)}, got {list(joint_names)}")
    get_spec(raw["model"])
    bad = non_finite(raw)
    if bad:
        raise ValueError(f"model {path} is unusable: {bad}")
    rp = raw["robot_params"]
    net = ZooModel(raw["model"], ModelConfig.from_dict(raw["model_config"]),
                   gear_ratio=rp["gear_ratio"], drive_gain=rp["drive_gain"],
                   max_torque=rp["max_torque"], norm=Normalisation(**raw["normalisation"]))
    try:
        net.load_state_dict(raw["state_dict"])
    except RuntimeError as error:
        raise ValueError(f"model {path} does not match its declared structure: {error}") from None
    meta = {k: raw.get(k) for k in ("train_config", "data", "metrics", "created", "version",
                                    "residual_spread")}
    robot_model = None
    if raw.get("robot_raw"):  # the nominal model the file was trained with, not today's params file
        robot_model = RobotModel(params_from_dict(raw["robot_raw"]))
    elif net.uses_nominal:  # an older file: the given params, else the file's robot type, loaded here
        robot_model = RobotModel(robot if isinstance(robot, RobotParams) else load_robot_params(raw["robot"]))
    return TrainedModel(net, robot=raw["robot"], joint_names=names, meta=meta, robot_model=robot_model)
