"""The robot-side verbs of ``delan``: ``rtde-record`` and ``rtde-serve`` (a controller's RTDE port)
and ``excite`` (identification trajectories for your arm). Registered by :mod:`delan_ros.cli`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable

from delan_ros.cli_args import CommandError, existing_path, positive_float, robot_arg


# -- rtde ---------------------------------------------------------------------------------------
def add_rtde_record(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("rtde-record", help="record a controller's RTDE stream into a bag (no ROS)",
                       description="Record a UR controller's RTDE stream (port 30004, read-only) into "
                       "a bag with the topics of the rtde_bridge node. Lost controller cycles are "
                       "counted and marked; Ctrl-C closes the bag with everything received.\n\n"
                       "example: delan rtde-record 192.168.1.10 --out run.mcap --duration 60",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("host", help="controller address")
    p.add_argument("--out", type=Path, required=True, help="output bag")
    p.add_argument("--duration", type=positive_float, help="seconds to record (default: until Ctrl-C)")
    p.add_argument("--frequency", type=positive_float, default=None,
                   help="RTDE frequency [Hz] (default: 500 on e-Series, 125 on CB3)")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap",
                   help="storage of a rosbag2 directory output (default mcap)")
    p.add_argument("--tcp-offset", type=float, nargs=6, metavar="V", default=None,
                   help="the controller's TCP in tool0 as x y z rx ry rz (default: TCP = tool0)")
    robot_arg(p, required=False)
    p.set_defaults(robot=None)  # recorded in the bag: only when the user names it
    p.add_argument("--rt-priority", type=int, default=0,
                   help="SCHED_FIFO priority for the reading threads (needs the privilege; 0: off)")
    p.set_defaults(handler=_run_rtde_record)


def _run_rtde_record(args: argparse.Namespace) -> int:
    import logging

    from delan_ros.rtde.probe import RtdeConnectionError
    from delan_ros.rtde.record import record

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    try:
        stats = record(args.host, args.out, duration=args.duration, frequency=args.frequency,
                       storage=args.storage, tcp_offset=args.tcp_offset, robot=args.robot,
                       rt_priority=args.rt_priority)
    except RtdeConnectionError as error:
        raise CommandError(str(error)) from None
    print(f"{args.out}: {stats.samples} samples, {stats.lost} lost in {stats.gaps} gaps "
          f"({100 * stats.loss_fraction:.3f} %), {stats.reconnects} reconnects")
    return 0


def add_rtde_serve(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("rtde-serve", help="serve a bag or the simulator over the RTDE protocol",
                       description="Act as a UR controller's RTDE port (protocol 2): stream a bag, "
                       "a simulated arm following a trajectory (delan excite; it starts from the "
                       "trajectory's beginning when the first client starts streaming, so start the "
                       "server first, then the recorder), or a nominal-model "
                       "simulation, at 500 Hz to ur_rtde / rtde_bridge. One server per port: stop "
                       "it (Ctrl-C) before serving another run.\n\nexamples:\n"
                       "  delan rtde-serve --bag run.mcap  (then: delan rtde-record "
                       "127.0.0.1 --out copy.mcap)\n"
                       "  delan rtde-serve --trajectory excite/excite_trajectory.yaml --robot ur10e "
                       "--effect viscous_friction:b=1.5,2,1,0.4,0.4,0.3",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bag", type=existing_path, help="bag to stream (default: simulator)")
    p.add_argument("--trajectory", type=existing_path, metavar="YAML",
                   help="a simulated arm following a JointTrajectory YAML (delan excite) with the "
                   "simulator's motor effects (--preset, --effect) and sensor noise")
    p.add_argument("--preset", choices=["ideal", "realistic"], default="realistic",
                   help="--trajectory: effects and noise of the simulated arm (default realistic)")
    p.add_argument("--effect", action="append", default=[], metavar="NAME[:KEY=V,..;KEY=V]",
                   help="--trajectory: add or override an effect (repeatable), e.g. "
                   "viscous_friction:b=0.5")
    p.add_argument("--no-noise", action="store_true", help="--trajectory: no sensor noise")
    p.add_argument("--seed", type=int, default=0, help="--trajectory: noise seed (default 0)")
    robot_arg(p, required=False)
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=30004, help="TCP port (default 30004, ur_rtde's)")
    p.add_argument("--rate", type=positive_float, default=None,
                   help="stream rate [Hz] (default: the bag's rate; 500 for the simulator)")
    p.add_argument("--duration", type=positive_float, help="stop after this many seconds")
    p.add_argument("--cb3", action="store_true", help="answer as a CB3 controller (version 3.15)")
    p.set_defaults(handler=_run_rtde_serve)


def _run_rtde_serve(args: argparse.Namespace) -> int:
    import logging
    import threading

    from delan_ros.rtde.server import CB3_VERSION, E_SERIES_VERSION, RtdeServer
    from delan_ros.rtde.source import StreamSource

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    if args.bag is not None and args.trajectory is not None:
        raise CommandError("give --bag or --trajectory, not both")
    if args.bag is not None:
        source = StreamSource.from_bag(args.bag, robot=args.robot, rate_hz=args.rate)
    elif args.trajectory is not None:
        from delan_ros.sim.effects import parse_effect_spec

        effects = dict(parse_effect_spec(text) for text in args.effect)
        source = StreamSource.from_trajectory(args.trajectory, args.robot, rate_hz=args.rate,
                                              preset_name=args.preset, effects=effects,
                                              noise=not args.no_noise, seed=args.seed)
    else:
        source = StreamSource.synthetic(args.robot, rate_hz=args.rate or (125.0 if args.cb3 else 500.0))
    version = CB3_VERSION if args.cb3 else E_SERIES_VERSION
    play = args.trajectory is not None  # the run starts when the first client (the recorder) does
    with RtdeServer(source, args.host, args.port, version=version,
                    play_on_first_client=play) as server:
        start = "from its start when the first client connects, " if play else ""
        print(f"serving {source.name} ({len(source)} samples, {len(source) / source.rate_hz:.1f} s, "
              f"{start}looped) at {source.rate_hz:g} Hz on {server.host}:{server.port}; Ctrl-C to "
              "stop", flush=True)
        threading.Event().wait(args.duration)
        print(f"sent {server.stats.packages_sent} data packages to {server.stats.connections} "
              "connection(s)")
    return 0


# -- excite -------------------------------------------------------------------------------------
def floats(count: int | tuple[int, ...]) -> Callable[[str], tuple[float, ...]]:
    counts = (count,) if isinstance(count, int) else count

    def parse(value: str) -> tuple[float, ...]:
        try:
            numbers = tuple(float(x) for x in value.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {value}") from None
        if len(numbers) not in counts:
            raise argparse.ArgumentTypeError(f"expected {' or '.join(map(str, counts))} numbers, "
                                             f"got {len(numbers)}")
        return numbers
    return parse


def _joint_range(value: str) -> tuple[str, float, float]:
    try:
        joint, span = value.split("=")
        lo, hi = (float(x) for x in span.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected JOINT=LO:HI (radians), got {value}") from None
    return joint, lo, hi


def add_excite(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "excite", help="excitation trajectories for identifying your own arm (URScript, JointTrajectory)",
        description="Design an identification run for your arm: paper Eq. 23 point-to-point moves and "
        "windowed Fourier blocks chosen for a well-conditioned identification regressor, inside the "
        "joint ranges, speed and acceleration limits and the keep-out (table plane, base cylinder; "
        "checked with forward kinematics on every sample), with a slow start and stop at the start "
        "pose. Writes excite.script (URScript: movej to the start, then servoj), "
        "excite_trajectory.yaml (trajectory_msgs/JointTrajectory for the UR driver's "
        "scaled_joint_trajectory_controller), excite_summary.json (condition number, limits, "
        "margins) and excite_joints.png.\n\nexamples:\n"
        "  delan excite --robot ur10e --duration 600 --out excite/\n"
        "  delan excite --robot ur10e --duration 120 --seed 1 --table-z -0.02 "
        "--joint-range shoulder_pan_joint=-1:1 --out check/",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    robot_arg(p)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--duration", type=positive_float, default=600.0,
                   help="seconds, slow start and stop included (default 600)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--start", type=floats(6), metavar="Q1,..,Q6",
                   help="start and end pose [rad] (default 0,-pi/2,pi/2,-pi/2,-pi/2,0)")
    p.add_argument("--joint-range", type=_joint_range, action="append", default=[],
                   metavar="JOINT=LO:HI", help="allowed range of a joint [rad] (name or 1-6; "
                   "repeatable; default: start +- 0.9-1.6 rad within the robot's limits)")
    p.add_argument("--table-z", type=float, default=0.0,
                   help="table plane height in the base frame [m] (default 0: the mounting plane)")
    p.add_argument("--clearance", type=float, default=0.05,
                   help="distance elbow, wrists, tool0 and TCP keep above the table [m] (default 0.05)")
    p.add_argument("--base-radius", type=float, default=0.2,
                   help="radius of the keep-out cylinder about the base axis [m] (default 0.2)")
    p.add_argument("--tcp-offset", type=floats(3), metavar="X,Y,Z",
                   help="TCP in tool0 [m], checked against the keep-out too (default: tool0)")
    p.add_argument("--velocity-fraction", type=positive_float, default=0.5,
                   help="share of the joint speed limits used (default 0.5)")
    p.add_argument("--acceleration", type=floats((1, 6)), default=(3.0,), metavar="A[,..]",
                   help="joint acceleration limit [rad/s^2], 1 or 6 values (default 3)")
    p.add_argument("--ramp-speed", type=positive_float, default=0.25,
                   help="peak joint speed of the slow start and stop [rad/s] (default 0.25)")
    p.add_argument("--block", type=positive_float, default=20.0,
                   help="seconds of each Fourier block (default 20)")
    p.add_argument("--candidates", type=int, default=8,
                   help="random draws per block, the best-conditioned kept (default 8)")
    p.add_argument("--script-rate", type=positive_float, default=None,
                   help="servoj rate of the URScript [Hz] (default: the robot's, 500 e-Series / 125 CB3)")
    p.add_argument("--trajectory-rate", type=positive_float, default=10.0,
                   help="points per second of the JointTrajectory YAML (default 10)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run_excite)


def _run_excite(args: argparse.Namespace) -> int:
    from delan_ros.excite.command import joint_ranges, run_excite, summary_text
    from delan_ros.excite.design import ExciteConfig

    config = ExciteConfig(duration=args.duration, start=args.start,
                          joint_ranges=joint_ranges(args.robot, args.joint_range),
                          velocity_fraction=args.velocity_fraction,
                          acceleration=tuple(args.acceleration), ramp_speed=args.ramp_speed,
                          table_z=args.table_z, clearance=args.clearance, base_radius=args.base_radius,
                          tcp_offset=tuple(args.tcp_offset or (0.0, 0.0, 0.0)),
                          block_s=args.block, candidates=args.candidates, seed=args.seed)
    summary = run_excite(args.robot, args.out, config, script_rate_hz=args.script_rate,
                         trajectory_rate_hz=args.trajectory_rate, progress=not args.no_progress)
    print(summary_text(summary, args.out))
    return 0


#: The robot-side verbs, in the order of ``delan --help``.
ROBOT_VERBS: list[Callable[[argparse._SubParsersAction], None]] = [
    add_rtde_record, add_rtde_serve, add_excite,
]
