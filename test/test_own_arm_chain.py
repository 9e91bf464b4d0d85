"""The own-arm chain end to end, CI-sized (docs/own-arm.md): delan excite -> the RTDE fixture playing a
simulated unit with friction unlike the nominal model's -> delan rtde-record (real ur_rtde client on
loopback) -> delan train -> delan replay on a held-out check run and the estimator node started with
``-p model:=...`` answering real messages. The held-out R² is printed at each step (``-s``)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rtde_receive")

from delan_ros.data.bags import iter_messages, read_bag  # noqa: E402
from delan_ros.own_arm import ChainConfig, run_chain  # noqa: E402
from delan_ros.metrics import r2  # noqa: E402

# CI size: 14 s identification run, 12 s check run (real time at 500 Hz), a few training epochs.
CI = ChainConfig(robot="ur10e", train_s=14.0, check_s=12.0, block_s=5.0, ramp_speed=0.5,
                 epochs=4, prior_steps=100)
# The nominal model (no friction) explains almost nothing of this unit's currents (R² about 0);
# a model of the unit trained on 14 s must explain at least 90 % of the held-out variance.
MIN_HELD_OUT_R2 = 0.90
NODE_SAMPLES = 1000  # samples of the check run that go through the estimator node
WARM_UP = 100  # of its answers left out of the comparison with the replay (filter start)


@pytest.fixture(scope="module")
def chain(tmp_path_factory) -> dict:
    work = tmp_path_factory.mktemp("own_arm")
    try:
        return run_chain(work, CI, log=print)
    except OSError as error:  # no free loopback address for port 30004
        pytest.skip(str(error))


def test_chain_gives_a_model_of_the_unit(chain) -> None:
    print(f"held-out R2: trained {chain['r2_held_out']:.4f}, nominal {chain['r2_nominal_held_out']:.4f}")
    assert chain["r2_held_out"] >= MIN_HELD_OUT_R2
    assert chain["r2_held_out"] > chain["r2_nominal_held_out"] + 0.5
    check = read_bag(chain["bags"]["check"], robot="ur10e")
    assert (check.stamps[-1] - check.stamps[0]) / 1e9 > 0.8 * CI.check_s  # really recorded


def test_estimator_node_with_the_model_answers_real_messages(chain) -> None:
    rclpy = pytest.importorskip("rclpy")
    from rclpy.executors import SingleThreadedExecutor

    from delan_ros import topics as T
    from delan_ros.nodes.estimator import EstimatorNode

    from nodes.rosutil import Player, arrays, joint_state, play, spin_until, stamp_of, wrench

    full = read_bag(chain["bags"]["check"], robot="ur10e")
    mid = len(full) // 2  # 2 s from the middle of the check run (past the slow start)
    rec = full.slice(max(mid - NODE_SAMPLES // 2, 0), mid + NODE_SAMPLES // 2)
    n = len(rec)
    names = list(rec.joint_names)
    rclpy.init()
    try:
        node = EstimatorNode(cli_args=["--ros-args", "-p", f"model:={chain['model']}",
                                       "-p", "robot:=ur10e", "-p", "qos_reliability:=reliable",
                                       "-p", "qos_depth:=5000"])
        player = Player(outputs=(T.PREDICTED_CURRENTS,))  # the only output read here
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        ex.add_node(player)
        try:
            assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1
                                              for p in player.pub.values())
                              and node.pub_current.get_subscription_count() >= 1, 20.0)
            msgs = []
            for k in range(n):
                s = int(rec.stamps[k])
                msgs += [(T.JOINT_STATES, joint_state(s, names, rec.q[k], rec.qd[k])),
                         (T.MOTOR_CURRENTS, joint_state(s, names, effort=rec.current[k])),
                         (T.WRENCH, wrench(s, rec.wrench[k]))]
            play(ex, player, msgs)
            got = player.got[T.PREDICTED_CURRENTS]
            seen = {"count": -1, "since": time.monotonic()}

            def finished() -> bool:  # every answer in, or none for 5 s (the node skips a few)
                if len(got) != seen["count"]:
                    seen["count"], seen["since"] = len(got), time.monotonic()
                last_answered = bool(got) and stamp_of(got[-1]) == int(rec.stamps[-1])  # in order
                return len(got) >= n - 5 or last_answered or time.monotonic() - seen["since"] > 5.0

            spin_until(ex, finished, 60.0)
        finally:
            ex.shutdown()
            node.destroy_node()
            player.destroy_node()
    finally:
        rclpy.shutdown()
    stamps, predicted = arrays(got)
    assert len(stamps) >= 0.95 * n
    index = np.searchsorted(rec.stamps, stamps)
    assert np.array_equal(rec.stamps[index], stamps)  # the outputs carry the input stamps
    # the node answers as `delan replay` of the same model did on the whole check run (past the
    # node's own start: its filters begin in the middle of the run), and as well as that explains
    # the measured currents
    offline = {stamp: list(m.effort) for _, stamp, m in
               iter_messages(Path(chain["model"]).parent / "replay_held_out.mcap", [T.PREDICTED_CURRENTS])}
    settled = slice(WARM_UP, None)
    reference = np.array([offline[int(s)] for s in stamps[settled]])
    spread = np.std(full.current, axis=0)  # each joint's current scale over the check run
    gap = np.sqrt(np.mean((predicted[settled] - reference) ** 2, axis=0)) / spread
    print(f"estimator node (-p model:=...) against the replay, RMS / current std of the run: {np.round(gap, 4)}; "
          f"R2 on these {len(stamps)} samples: {float(np.mean(r2(rec.current[index], predicted))):.4f}")
    assert np.all(gap < 0.02), gap
    err_node = np.sum((predicted[settled] - rec.current[index][settled]) ** 2)
    err_replay = np.sum((reference - rec.current[index][settled]) ** 2)
    assert err_node <= 1.05 * err_replay
