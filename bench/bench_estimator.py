"""Estimator speed: core at batch 1 (p50/p99 per sample), node end-to-end latency on real DDS,
replay throughput; each against a baseline measured in the same process.

    OMP_NUM_THREADS=1 taskset -c 0 python bench/bench_estimator.py [--model M.pt] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from delan_ros.estimation.contacts import synthesize  # noqa: E402
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, make_model  # noqa: E402
from delan_ros.estimation.sync import SyncedSample  # noqa: E402
from delan_ros.robot.model import load_robot  # noqa: E402


def pct(x: list[float]) -> dict[str, float]:
    a = np.array(x) * 1e6
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
            "mean_us": float(a.mean())}


def bench_core(model_arg: str, n: int) -> dict:
    d = synthesize(load_robot("ur10e"), n / 500.0, n_contacts=2, seed=1)
    model = make_model(model_arg, "ur10e")
    core = EstimatorCore(model, EstimatorConfig())
    samples = [SyncedSample(int(s), q, qd, i, "motor_currents", None, k == 0)
               for k, (s, q, qd, i) in enumerate(zip(d.stamps, d.q, d.qd, d.current))]
    core_t, base_t = [], []
    for s in samples:
        t0 = time.perf_counter()
        core.process(s)
        core_t.append(time.perf_counter() - t0)
    zero = np.zeros(6)
    for s in samples:  # baseline: the model's own batch-1 prediction
        t0 = time.perf_counter()
        model.predict(s.q, s.qd, zero)
        base_t.append(time.perf_counter() - t0)
    out = {"core": pct(core_t[10:]), "model_predict_baseline": pct(base_t[10:])}
    out["core_rate_hz"] = 1e6 / out["core"]["mean_us"]
    out["ratio_core_over_predict_p50"] = out["core"]["p50_us"] / out["model_predict_baseline"]["p50_us"]
    out["interleaved"] = _interleaved(model_arg, samples)
    return out


def _interleaved(model_arg: str, samples: list) -> dict:
    """Core and baseline ``predict`` timed sample by sample in turn (a fresh core; the baseline on
    its own model instance, so a stateful model's history stays the core's): both see the same
    load, so their ratio holds on a busy machine where the two loops above drift apart."""
    core = EstimatorCore(make_model(model_arg, "ur10e"), EstimatorConfig())
    model = make_model(model_arg, "ur10e")
    zero = np.zeros(6)
    core_t, base_t = [], []
    for s in samples:
        t0 = time.perf_counter()
        core.process(s)
        t1 = time.perf_counter()
        model.predict(s.q, s.qd, zero)
        base_t.append(time.perf_counter() - t1)
        core_t.append(t1 - t0)
    core_p, base_p = pct(core_t[10:]), pct(base_t[10:])
    return {"core": core_p, "model_predict_baseline": base_p,
            "ratio_core_over_predict_p50": core_p["p50_us"] / base_p["p50_us"]}


def bench_replay(model_arg: str, seconds: float) -> dict:
    from delan_ros.data.bags import read_bag, write_recording
    from delan_ros.data.recording import Recording
    from delan_ros.estimation.replay import replay

    d = synthesize(load_robot("ur10e"), seconds, n_contacts=5, seed=2)
    rec = Recording(stamps=d.stamps, q=d.q, qd=d.qd, current=d.current, wrench=d.wrench)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "in.mcap"
        write_recording(bag, rec)
        t0 = time.perf_counter()
        read_bag(bag, robot="ur10e")
        read_s = time.perf_counter() - t0
        res = replay(bag, model_arg, Path(tmp) / "out.mcap")
        res2 = replay(bag, model_arg, Path(tmp) / "out2.mcap", with_inputs=False)
    n = len(rec)
    thr = res.report["throughput"]
    return {"samples": n, "estimator_samples_per_s": thr["samples_per_s"],
            "with_io_samples_per_s": thr["samples_per_s_with_io"],
            "outputs_only_with_io_samples_per_s": res2.report["throughput"]["samples_per_s_with_io"],
            "baseline_read_bag_samples_per_s": n / read_s}


def bench_node_inline(n: int) -> dict:
    """In-node cost: the three subscription callbacks + core + four publishes, called directly."""
    import rclpy

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from delan_ros.nodes.estimator import EstimatorNode
    from nodes.rosutil import joint_state, wrench

    rclpy.init()
    d = synthesize(load_robot("ur10e"), n / 500.0, seed=3)
    names = list(load_robot("ur10e").joint_names)
    est = EstimatorNode()
    msgs = [(joint_state(int(s), names, d.q[k], d.qd[k]), joint_state(int(s), names,
             effort=d.current[k]), wrench(int(s), d.wrench[k])) for k, s in enumerate(d.stamps)]
    t = []
    for js, cu, w in msgs:
        t0 = time.perf_counter()
        est.on_wrench(w)
        est.on_joint_state(js)
        est.on_currents(cu)
        t.append(time.perf_counter() - t0)
    published = est.online.published
    est.destroy_node()
    rclpy.shutdown()
    return {"per_sample": pct(t[50:]), "published": published}


def bench_node_dds(n: int) -> dict:
    """End to end over DDS: this process publishes at 500 Hz, the estimator runs in its own process;
    latency = arrival of /delan/collision_residual - publish of the sample's last input."""
    import os
    import subprocess

    import rclpy

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from delan_ros import topics as T
    from delan_ros.nodes.spin import events_executor
    from nodes.rosutil import Player, joint_state, stamp_of, wrench

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    every_cpu = set(range(os.cpu_count() or 1))  # not pinned with this process (taskset)
    proc = subprocess.Popen([sys.executable, "-m", "delan_ros.nodes.estimator", "--ros-args",
                             "-p", "qos_reliability:=reliable", "--log-level", "warn"], env=env,
                            preexec_fn=lambda: os.sched_setaffinity(0, every_cpu))
    rclpy.init()
    try:
        d = synthesize(load_robot("ur10e"), n / 500.0, seed=3)
        names = list(load_robot("ur10e").joint_names)
        player = Player()
        sent: dict[int, float] = {}
        got: dict[int, float] = {}

        class Arrivals(list):
            def append(self, msg):  # noqa: D102 - arrival time per stamp
                got[stamp_of(msg)] = time.perf_counter()
        player.got[T.COLLISION_RESIDUAL] = Arrivals()
        ex = events_executor()  # the estimator process spins the same kind (its main())
        if ex is None:
            from rclpy.executors import SingleThreadedExecutor
            ex = SingleThreadedExecutor()
        ex.add_node(player)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (
                all(p.get_subscription_count() for p in player.pub.values())
                and player.count_publishers(T.COLLISION_RESIDUAL)):
            ex.spin_once(timeout_sec=0.05)
        time.sleep(1.0)
        k = 0

        def tick() -> None:
            nonlocal k
            if k >= n:
                return
            s = int(d.stamps[k])
            player.pub[T.WRENCH].publish(wrench(s, d.wrench[k]))
            player.pub[T.JOINT_STATES].publish(joint_state(s, names, d.q[k], d.qd[k]))
            player.pub[T.MOTOR_CURRENTS].publish(joint_state(s, names, effort=d.current[k]))
            sent[s] = time.perf_counter()
            k += 1
        player.create_timer(1 / 500.0, tick)
        end = time.monotonic() + n / 500.0 + 30
        while time.monotonic() < end and (k < n or len(got) < len(sent)):
            ex.spin_once(timeout_sec=0.001)
            if k >= n and time.monotonic() > end - 28:
                break
        lat = [got[s] - sent[s] for s in sent if s in got]
        player.destroy_node()
    finally:
        rclpy.shutdown()
        proc.terminate()
        proc.wait(timeout=20)
    return {"samples_sent": len(sent), "samples_received": len(lat), "executor": type(ex).__name__,
            "end_to_end": pct(lat[50:]) if len(lat) > 60 else None}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="nominal")
    ap.add_argument("--samples", type=int, default=5000)
    ap.add_argument("--replay-seconds", type=float, default=60.0)
    ap.add_argument("--no-node", action="store_true")
    ap.add_argument("--only-node", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    result = {"machine": f"{platform.processor() or platform.machine()}, python "
              f"{platform.python_version()}", "model": args.model,
              "load_average": list(os.getloadavg())}
    if not args.only_node:
        result["core_batch1"] = bench_core(args.model, args.samples)
        result["replay"] = bench_replay(args.model, args.replay_seconds)
    if not args.no_node:
        result["node_inline"] = bench_node_inline(min(args.samples, 3000))
        result["node_dds"] = bench_node_dds(min(args.samples, 2500))
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
