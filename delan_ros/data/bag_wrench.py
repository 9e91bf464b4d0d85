"""A bag's wrench in tool0 by its ``header.frame_id``: the one reading of ``delan replay``,
``evaluate``, ``diagnose`` and ``train``.

:func:`~delan_ros.data.bagreader.read_bag` keeps the wrench as recorded and notes the frame_ids it
came in (``meta['frame_ids']``). :func:`wrench_in_tool0` reads them as the estimator node does
(:class:`~delan_ros.data.wrench_frame.WrenchFrames`): ``tool0`` / ``""`` as it is,
``tool0_controller`` (the UR driver's TCP: TCP axes, moment about the TCP) moved to the flange with
the ``tcp_offset`` given (the estimator's params file) or, without one, with the offset measured
from the bag's TCP pose against the flange forward kinematics; the driver's tf prefix
(``ur_tool0_controller``) is the ``tf_prefix`` given, else the prefix of the bag's joint names.
Any other frame, several frames in one bag, or the TCP frame without an offset: the wrench is
dropped with one warning line and the command goes on without it.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Mapping

import numpy as np

from delan_ros import topics as T
from delan_ros.data.recording import Recording
from delan_ros.robot.params import RobotParams
from delan_ros.data.wrench_frame import (FLANGE_FRAMES, TCP_FRAME, WrenchFrames,
                                               tcp_offset_from_pose)

log = logging.getLogger(__name__)

POSE_SAMPLES = 200  # TCP pose messages (the first inside the run) that measure the TCP offset


def wrench_in_tool0(rec: Recording, frames: WrenchFrames | None = None, *,
                    topics: Mapping[str, str] | None = None,
                    robot: RobotParams | str | Path | None = None
                    ) -> tuple[Recording, str | None]:
    """``rec`` with its wrench in tool0, or without a wrench and the warning saying why.

    Args:
        rec: a recording of :func:`~delan_ros.data.bagreader.read_bag` (others, e.g. CSV imports,
            are returned as they are: their wrench is in tool0 by construction).
        frames: ``tcp_offset`` / ``tf_prefix`` (``frames_from_params`` of the estimator params).
        topics: the bag's input topics (``read_bag``'s), for the TCP pose topic.
        robot: robot of the flange forward kinematics (default ``meta['robot']``, else ur10e).
    """
    ids = rec.meta.get("frame_ids", {}).get(T.WRENCH)
    if rec.wrench is None or ids is None:
        return rec, None
    source = rec.meta.get("source", "recording")
    frames = frames or WrenchFrames()
    prefix = frames.tf_prefix or str(rec.meta.get("tf_prefix", ""))
    use = WrenchFrames(frames.tcp_offset, tf_prefix=prefix)
    if len(ids) > 1:
        return _dropped(rec, f"{source}: the wrench comes in several frames {ids}; the bag's "
                             "wrench is not used")
    frame_id = ids[0] if ids else ""
    name = use.frame(frame_id)
    if name not in FLANGE_FRAMES + (TCP_FRAME,):
        with_prefix = f", with the tf prefix '{prefix}'" if prefix else ""
        return _dropped(rec, f"{source}: wrench in unknown frame '{frame_id}' (accepted: "
                             f"{T.TOOL_FRAME}, {TCP_FRAME}{with_prefix}); the bag's wrench is "
                             "not used")
    if name == TCP_FRAME and use.tcp_offset is None:
        offset, pose_topic = measured_tcp_offset(rec, topics=topics, robot=robot)
        if offset is None:
            return _dropped(rec, f"{source}: wrench in '{frame_id}' (the TCP) but no TCP offset: "
                                 "give the estimator's params file with tcp_offset (--params-file)"
                                 f" or record the driver's TCP pose ({T.TCP_POSE_BROADCASTER}); "
                                 "the bag's wrench is not used")
        log.info("%s: TCP offset from %s: %s [m, rad] in tool0", source, pose_topic,
                 np.round(offset, 4).tolist())
        use.set_tcp_offset(offset)
    return replace(rec, wrench=use.to_tool0(frame_id, rec.wrench)), None


def measured_tcp_offset(rec: Recording, *, topics: Mapping[str, str] | None = None,
                        robot: RobotParams | str | Path | None = None) -> tuple[np.ndarray | None, str | None]:
    """The TCP offset [x, y, z, rx, ry, rz] in tool0 from the bag's TCP pose against the flange
    forward kinematics at the same instants (joint positions interpolated), over the first
    :data:`POSE_SAMPLES` poses (median position, mean rotation); (None, None) without a pose inside
    the run.

    The pose topic: the one ``topics`` maps ``/tcp_pose`` to, else the driver's
    ``tcp_pose_broadcaster/pose`` (any namespace), else ``/tcp_pose``.
    """
    from delan_ros.data.bagreader import bag_topics, iter_messages
    from delan_ros.robot.model import load_robot

    path = rec.meta.get("source")
    if not path or not Path(path).exists() or len(rec) < 2:
        return None, None
    available = bag_topics(path)
    driver = sorted(t for t in available if t.endswith(T.TCP_POSE_BROADCASTER))
    candidates = [(topics or {}).get(T.TCP_POSE)] + driver + [T.TCP_POSE]
    topic = next((t for t in candidates if t in available
                  and available[t][0] == T.MSG_TYPES[T.TCP_POSE]), None)
    if topic is None:
        return None, None
    stamps, poses = [], []
    messages = iter_messages(path, [topic])
    try:
        for _topic, stamp, msg in messages:
            if rec.stamps[0] <= stamp <= rec.stamps[-1]:
                p, o = msg.pose.position, msg.pose.orientation
                stamps.append(stamp)
                poses.append([p.x, p.y, p.z, o.x, o.y, o.z, o.w])
                if len(stamps) >= POSE_SAMPLES:
                    break
    finally:
        messages.close()
    if not stamps:
        return None, None
    t = (np.asarray(stamps) - rec.stamps[0]) * 1e-9
    t_rec = (rec.stamps - rec.stamps[0]) * 1e-9
    q = np.stack([np.interp(t, t_rec, rec.q[:, j]) for j in range(rec.q.shape[1])], axis=1)
    model = load_robot(robot or rec.meta.get("robot") or "ur10e")
    flange = model.pose_batch(q)
    pose = np.asarray(poses)
    return tcp_offset_from_pose(flange.position, flange.rotation, pose[:, :3], pose[:, 3:]), topic


def _dropped(rec: Recording, warning: str) -> tuple[Recording, str]:
    return replace(rec, wrench=None), warning
