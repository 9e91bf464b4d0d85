"""`delan rtde-serve` and `delan rtde-record` as a user runs them: Ctrl-C closes a readable bag."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("rtde_receive")

from delan_ros.data.bags import read_bag  # noqa: E402
from delan_ros.rtde.fixture import free_loopback_host  # noqa: E402
from delan_ros.rtde.probe import RtdeConnectionError, probe  # noqa: E402


def _wait_for_server(host: str, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"rtde-serve exited: {proc.communicate()}")
        try:
            probe(host, ["timestamp"], timeout=1.0)
            return
        except RtdeConnectionError:
            time.sleep(0.2)
    raise AssertionError("rtde-serve did not come up")


def test_serve_then_record_until_sigint(tmp_path) -> None:
    host = free_loopback_host()
    serve = subprocess.Popen([sys.executable, "-m", "delan_ros.cli", "rtde-serve", "--host", host,
                              "--duration", "40"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    out = tmp_path / "live.mcap"
    try:
        _wait_for_server(host, serve)
        rec = subprocess.Popen([sys.executable, "-m", "delan_ros.cli", "rtde-record", host,
                                "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
        deadline = time.monotonic() + 20.0  # the bag opens once the controller answered
        while time.monotonic() < deadline and not any(tmp_path.glob(".live.mcap.*")):
            assert rec.poll() is None, rec.communicate()
            time.sleep(0.1)
        time.sleep(1.5)
        rec.send_signal(signal.SIGINT)
        stdout, stderr = rec.communicate(timeout=20)
        assert rec.returncode == 0, stderr
        assert "samples" in stdout and "lost" in stdout
    finally:
        serve.send_signal(signal.SIGINT)
        serve.communicate(timeout=20)
    recording = read_bag(out)
    assert len(recording) > 100
    assert recording.rate_hz == pytest.approx(500.0)
    assert np.all(np.isfinite(recording.q))
    assert not any(tmp_path.glob(".live.mcap.*"))  # the temporary file was moved into place


def test_served_trajectory_starts_when_the_recorder_does(tmp_path) -> None:
    """Issue 20.4: the served trajectory looped from the server's own start, so a recording made a
    few seconds later began partway through. Now the first client gets its first point; the
    second server's name says which run it serves."""
    from delan_ros.excite.outputs import write_joint_trajectory
    from delan_ros.robot.params import load_robot_params

    names = load_robot_params("ur5e").joint_names
    t = np.array([0.0, 4.0, 8.0])
    start = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    q = np.stack([start, start + 0.8, start])  # 0.2 rad/s on average: far from the start after 3 s
    folder = tmp_path / "check"
    folder.mkdir()
    write_joint_trajectory(folder / "excite_trajectory.yaml", names, t, q, np.zeros_like(q),
                           np.zeros_like(q))
    host = free_loopback_host()
    serve = subprocess.Popen([sys.executable, "-m", "delan_ros.cli", "rtde-serve", "--trajectory",
                              str(folder / "excite_trajectory.yaml"), "--robot", "ur5e", "--preset",
                              "ideal", "--no-noise", "--host", host, "--duration", "40"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = tmp_path / "check.mcap"
    try:
        time.sleep(3.0)  # the server runs a while before the recorder starts
        _wait_for_server_port(host, serve)
        done = subprocess.run([sys.executable, "-m", "delan_ros.cli", "rtde-record", host, "--out",
                               str(out), "--duration", "1", "--robot", "ur5e"],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
    finally:
        serve.send_signal(signal.SIGINT)
        stdout, _ = serve.communicate(timeout=20)
    assert f"serving trajectory {folder / 'excite_trajectory.yaml'}" in stdout
    recording = read_bag(out)
    assert np.abs(recording.q[0] - start).max() < 0.01, recording.q[0] - start


def _wait_for_server_port(host: str, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    """Wait until the port accepts TCP connections, without starting an RTDE stream."""
    import socket

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            socket.create_connection((host, 30004), timeout=1.0).close()
            return
        except OSError:
            time.sleep(0.2)
    raise AssertionError("rtde-serve did not come up")
