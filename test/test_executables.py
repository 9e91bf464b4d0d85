"""The three ROS executables, as the README's set-up installs them (console scripts next to the
venv's python: ``.venv/bin/estimator``, no ``ros2`` command needed), start, log what they are, and
stop cleanly on SIGINT. (The colcon way, ``ros2 run``: scripts/check_colcon.sh, run by CI.)"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("node", ["estimator", "recorder", "rtde_bridge"])
def test_starts_and_stops_on_sigint(node, tmp_path):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    log = tmp_path / f"{node}.log"
    with open(log, "w") as out:
        script = Path(sys.executable).parent / node  # .venv/bin/<node> (setup.py console_scripts)
        assert script.is_file(), f"{script} missing: the README's set-up installs it"
        proc = subprocess.Popen([str(script), "--ros-args", "-r", f"__node:={node}_exe_test"],
                                stdout=out, stderr=subprocess.STDOUT, env=env, cwd=tmp_path)
        try:
            deadline = time.monotonic() + 60
            while "started" not in log.read_text() and time.monotonic() < deadline:
                assert proc.poll() is None, log.read_text()
                time.sleep(0.1)
            assert "started" in log.read_text(), log.read_text()
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=30) == 0, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
    assert "Traceback" not in log.read_text()
