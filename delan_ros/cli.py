"""``delan <verb>``: the offline command line (no ROS needed).

Each verb has an ``_add_<verb>`` that declares its options (its help text is the first docstring line)
and a ``_run_<verb>`` that calls the core and returns an exit code. Domain errors become one
``ERROR:`` line and exit code 1. The robot-side verbs (``rtde-record``, ``rtde-serve``, ``excite``)
live in :mod:`delan_ros.cli_robot`, the options the verbs share in :mod:`delan_ros.cli_args`; this
module is the one entry point and builds the parser.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

from delan_ros.cli_args import (CommandError, bag_frames, bag_robot_arg, bag_topics, bags_robot,
                                estimator_params, existing_path, positive_float, robot_arg,
                                robot_params, topic_args)
from delan_ros.cli_robot import ROBOT_VERBS


# -- import -------------------------------------------------------------------------------------
def _add_import(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="convert a CSV log (identification / ur_rtde recorder) into a bag",
                       description="Convert a CSV log into a bag of CONTRACT section 2. Corrupt rows are "
                       "dropped and counted, never kept.\n\nexample: delan import run.csv --robot ur10e "
                       "--out run.mcap", formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", type=existing_path, help="CSV file")
    robot_arg(p)
    p.add_argument("--out", type=Path, required=True, help="output bag (.mcap file or rosbag2 directory)")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap",
                   help="storage of a rosbag2 directory output (default mcap)")
    p.add_argument("--lines", type=_line_range, metavar="FIRST:LAST",
                   help="keep only the rows of these file lines (1-based, inclusive)")
    p.add_argument("--compress", action="store_true", help="zstd-compress the MCAP chunks")
    p.add_argument("--tcp-offset", type=_tcp_offset_arg, metavar="X,Y,Z[,RX,RY,RZ]|auto",
                   help="recorder CSVs: the controller's TCP in tool0 ([m], rotation vector), so "
                   "that actual_TCP_* can be moved to the flange; 'auto' estimates it from the "
                   "robot model (default: TCP = flange)")
    p.set_defaults(handler=_run_import)


def _tcp_offset_arg(value: str) -> str | tuple[float, ...]:
    if value == "auto":
        return value
    try:
        numbers = tuple(float(x) for x in value.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 3 or 6 comma-separated numbers or 'auto', "
                                         f"got {value}") from None
    if len(numbers) not in (3, 6):
        raise argparse.ArgumentTypeError(f"expected 3 or 6 numbers, got {len(numbers)}")
    return numbers


def _line_range(value: str) -> tuple[int, int]:
    try:
        first, last = (int(x) for x in value.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FIRST:LAST line numbers, got {value}") from None
    if not 1 <= first < last:
        raise argparse.ArgumentTypeError(f"need 1 <= FIRST < LAST, got {value}")
    return first, last


def _run_import(args: argparse.Namespace) -> int:
    from delan_ros.data.importers import import_csv_to_bag

    report = import_csv_to_bag(args.file, robot_params(args.robot), args.out, storage=args.storage,
                               lines=args.lines, compress=args.compress,
                               tcp_offset=args.tcp_offset)
    print(report.summary())
    return 0


# -- info ---------------------------------------------------------------------------------------
def _add_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summarise a bag: topics, samples, duration, rate, ranges",
                       description="A first look at a bag: every topic with its message type, count "
                       "and rate; the recording it holds (samples, duration, rate, bag metadata such "
                       "as the robot, value ranges); and for the estimator's outputs (delan replay, "
                       "a recorded estimator node) the R2 of /delan/predicted_currents against the "
                       "measured currents, the collision events and the /delan/wrench range.\n\n"
                       "examples:\n  delan info bags/ur10e_test_same_slice.mcap\n"
                       "  delan info out/replay.mcap", formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", type=existing_path, help="bag (.mcap, rosbag2 directory)")
    p.add_argument("--robot", "--ur-type", dest="robot", default=None,
                   help="robot type or params YAML whose joint names the messages carry (default: "
                   "the UR joint names)")
    p.set_defaults(handler=_run_info)


def _run_info(args: argparse.Namespace) -> int:
    from delan_ros.data.summary import summarize_bag

    print(summarize_bag(args.bag, robot=robot_params(args.robot)))
    return 0

# -- verbs filled by later work (each owner replaces its stub) ---------------------------------
def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help="simulate excitation runs with external forces and motor effects",
        description="Simulate excitation trajectories of the nominal model with an external-force "
        "scenario and effects of the CONTRACT section 6 catalogue; writes one bag per trajectory and "
        "truth.json (every effect and parameter used). Deterministic for a seed.\n\nexamples:\n"
        "  delan simulate --robot ur5 --trajectories 200 --duration 8 --rate 50 --sim-rate 500 "
        "--out ur5_set\n"
        "  delan simulate --robot ur10e --scenario impact --magnitude 1.5 --out sim\n"
        "  delan simulate --robot ur10e --effect viscous_friction:b=0.5,1,1,0.2,0.2,0.2 "
        "--effect payload:mass=1.2;com=0,0,0.05 --out sim",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    robot_arg(p)
    p.add_argument("--out", type=Path, required=True, help="output folder for bags and truth JSON")
    p.add_argument("--trajectories", type=int, default=1, help="number of trajectories (default 1)")
    p.add_argument("--duration", type=positive_float, default=8.0, help="seconds each (default 8)")
    p.add_argument("--rate", type=positive_float, help="output rate [Hz] (default: the robot's RTDE "
                   "rate, 500 e-Series / 125 CB3)")
    p.add_argument("--sim-rate", type=positive_float, help="internal rate [Hz], an integer multiple "
                   "of --rate; the output is decimated (default: --rate)")
    p.add_argument("--trajectory", choices=["ptp", "fourier", "eq23"], default="ptp",
                   help="ptp: rest-to-rest moves with dwells of 0.3-2 s (some joints holding while "
                   "others move); fourier: multi-harmonic; eq23: one paper Eq. 23 move (default ptp)")
    p.add_argument("--scenario", default="none", help="external force: none, random_disturbance, "
                   "vibration, push_pull, load_unload, cyclic, impact, ramp, transport (default none)")
    p.add_argument("--magnitude", type=float, default=1.0,
                   help="force scale factor (Table 3 peaks 10 N x scale; transport: paper ranges x scale)")
    p.add_argument("--preset", choices=["ideal", "realistic"], default="ideal",
                   help="ideal: rigid body + drive gain; realistic: friction, rotor inertia, offsets, noise")
    p.add_argument("--effect", action="append", default=[], metavar="NAME[:KEY=V,..;KEY=V]",
                   help="add an effect of the catalogue (repeatable), e.g. viscous_friction:b=0.5")
    p.add_argument("--effects", type=existing_path, metavar="YAML",
                   help="params overlay (delan diagnose --write-overlay) or a YAML mapping effect name -> "
                   "parameters (merged before --effect)")
    p.add_argument("--no-noise", action="store_true", help="no sensor noise, whatever the preset")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--format", choices=["mcap", "rosbag2-mcap", "rosbag2-sqlite3"], default="mcap",
                   help="bare .mcap files or rosbag2 directories (default mcap)")
    p.add_argument("--truth-extras", action="store_true",
                   help="also record true qdd and motor torque (/rtde/sim_qdd, /rtde/sim_torque)")
    p.add_argument("--compress", action="store_true", help="zstd-compress MCAP chunks (~3x smaller)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run_simulate)


def _run_simulate(args: argparse.Namespace) -> int:
    from delan_ros.sim.overlay import load_overlay
    from delan_ros.sim.effects import Effects, parse_effect_spec
    from delan_ros.sim.motor import NoiseModel
    from delan_ros.robot.model import RobotModel
    from delan_ros.sim.simulate import SimConfig, simulate

    robot = RobotModel(robot_params(args.robot))  # resolved once, passed as a value
    effects = Effects.none()
    if args.effects is not None:  # a params overlay (delan diagnose --write-overlay) or bare effects
        effects = load_overlay(args.effects, args.robot)  # validated there, once
    given = dict(parse_effect_spec(text) for text in args.effect)
    effects = effects.union(Effects.from_dict(given))  # the --effect ones validated here, once
    config = SimConfig(robot=args.robot, trajectories=args.trajectories, duration=args.duration,
                       rate_hz=args.rate, sim_rate_hz=args.sim_rate, trajectory=args.trajectory,
                       scenario=args.scenario, magnitude=args.magnitude, preset=args.preset,
                       effects=effects, noise=NoiseModel() if args.no_noise else None,
                       seed=args.seed, truth_extras=args.truth_extras)
    paths = simulate(config, args.out, fmt=args.format, progress=not args.no_progress,
                     compress=args.compress, robot=robot)
    print(f"wrote {len(paths)} bag(s) and truth.json to {args.out}")
    return 0


def _add_train(sub: argparse._SubParsersAction) -> None:
    from delan_ros.models.registry import MODELS

    p = sub.add_parser("train", help="train a model (ffnn, delan, ..., delan-mkf) on bags",
                       description="Train a model of the paper's Table 1 on bags (or CSV logs of "
                       "shared/data). The defaults are the recommended settings.\n\nexample: delan "
                       "train run1.mcap run2.mcap --model delan-motor --out m.pt   (the robot the bags "
                       "record; --robot ur10e for bags and CSV logs that record none)",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+", type=existing_path, help="training bags")
    p.add_argument("--model", required=True, choices=list(MODELS), help="model name (Table 1 of the paper)")
    bag_robot_arg(p)
    p.add_argument("--out", type=Path, required=True, help="output model file (.pt)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--epochs", type=int, default=None,
                   help="maximum epochs (default 150); 0: the least-squares identification only, "
                        "no gradient phase (docs/models.md, Training)")
    p.add_argument("--lambda", dest="lam", type=float, default=None,
                   help="weight of the kinematic loss of jf / kf models (default 1)")
    p.add_argument("--data-fraction", type=positive_float, default=1.0,
                   help="use this fraction of the training samples (default 1)")
    p.add_argument("--val-fraction", type=positive_float, default=None,
                   help="fraction of trajectories held out for early stopping (default 0.15)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--max-minutes", type=positive_float, default=None,
                   help="wall-clock cap of the training loop (default 8)")
    p.add_argument("--resample-hz", type=positive_float, default=None,
                   help="resample the bags to this rate first")
    p.add_argument("--prior-steps", type=int, default=None,
                   help="steps fitting the networks to the nominal model first (default 1500)")
    p.add_argument("--fixed-friction", action="store_true",
                   help="keep the configured friction structure (default: the least-squares start "
                        "picks held / memoryless friction and the Coulomb velocity scale on validation)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    topic_args(p)
    p.set_defaults(handler=_run_train)


def _run_train(args: argparse.Namespace) -> int:
    from delan_ros.training.commands import train_from_files
    from delan_ros.training.config import TrainConfig

    given = {key: value for key, value in (
        ("epochs", args.epochs), ("lam", args.lam), ("val_fraction", args.val_fraction),
        ("max_minutes", args.max_minutes), ("prior_steps", args.prior_steps)) if value is not None}
    config = TrainConfig(model=args.model, seed=args.seed, data_fraction=args.data_fraction,
                         threads=args.threads, progress=not args.no_progress,
                         friction_select=not args.fixed_friction, **given)
    robot = robot_params(bags_robot(args.bags, args.robot))  # resolved once, passed as a value
    from delan_ros.estimation.calibrate import calibrate_after_training

    topics = bag_topics(args)
    result, text = train_from_files(args.bags, robot, args.out, config, resample_hz=args.resample_hz,
                                    topics=topics, frames=bag_frames(args))
    print(text)
    print(calibrate_after_training(args.out, args.bags, robot, topics,
                                   result.data_summary["external_forces"]))
    return 0


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="evaluate a trained model on bags (NMSE, RMSE, R2)",
                       description="Predict the currents of bags with a model (offline, the whole bag "
                       "at once, non-causal accelerations as in training) and report per-joint NMSE, "
                       "RMSE and R2 (CONTRACT section 4), per bag and over all; --plots writes "
                       "measured vs predicted currents per bag. A bag recorded on another robot than "
                       "the model's is refused.\n\nexamples:\n"
                       "  delan evaluate trained_models/ur10e_delan_motor.pt "
                       "bags/ur10e_test_same_slice.mcap --report out/eval.json --plots out/eval\n"
                       "  delan evaluate unit.yaml check.mcap --report out/overlay.json   (an overlay "
                       "of delan diagnose --write-overlay)",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", type=existing_path,
                   help="model file (.pt) or overlay (.yaml, delan diagnose --write-overlay)")
    p.add_argument("bags", nargs="+", type=existing_path, help="test bags")
    p.add_argument("--report", type=Path, required=True, help="report JSON")
    p.add_argument("--plots", type=Path, help="folder for plots")
    p.add_argument("--robot", "--ur-type", dest="robot", default=None,
                   help="expected robot (error if the model is for another)")
    topic_args(p)
    p.set_defaults(handler=_run_evaluate)


def _run_evaluate(args: argparse.Namespace) -> int:
    from delan_ros.training.commands import evaluate_files

    robot = robot_params(args.robot)  # resolved once, passed as a value
    _, text = evaluate_files(args.model, args.bags, args.report, plots=args.plots, robot=robot,
                             topics=bag_topics(args), frames=bag_frames(args))
    print(text)
    return 0


def _add_calibrate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="fit a model's contact-free residual spread (collision "
                       "thresholds from one false-alarm rate) and store it in the model file",
                       description="Run the estimator with MODEL over contact-free recordings and fit "
                       "the spread of its collision residual as a function of the state (rest / "
                       "moving, speed, acceleration, reversals, program starts and stops); the "
                       "spread is stored in the model file (or overlay), and the estimator then "
                       "derives its per-sample thresholds from one number, false_alarms_per_hour. "
                       "`delan train` runs this step on its training data.\n\nexamples:\n"
                       "  delan calibrate model.pt train/*.mcap\n"
                       "  delan calibrate unit.yaml run.mcap --out unit_calibrated.yaml",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", type=existing_path, help="model file (.pt) or overlay (.yaml)")
    p.add_argument("bags", nargs="+", type=existing_path,
                   help="contact-free recordings (bags or CSV logs), e.g. the training data")
    p.add_argument("--out", type=Path, help="write a calibrated copy here (default: in place)")
    p.add_argument("--robot", "--ur-type", dest="robot", default=None, help="expected robot")
    p.set_defaults(handler=_run_calibrate)


def _run_calibrate(args: argparse.Namespace) -> int:
    from delan_ros.estimation.calibrate import calibrate, thresholds_text

    robot = robot_params(args.robot)  # resolved once, passed as a value
    path, spread = calibrate(args.model, args.bags, robot=robot, out=args.out)
    print(f"residual spread of {len(args.bags)} recording(s) stored in {path}; "
          f"{thresholds_text(spread)}")
    return 0


def _model_arg(value: str) -> str:
    if value != "nominal" and not Path(value).exists():
        raise argparse.ArgumentTypeError(f"no such model file: {value} (or use 'nominal')")
    return value


def _add_replay(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="run the estimator over a bag offline and write its outputs",
                       description="Run the estimator core (the `estimator` node's) over a bag as fast "
                       "as possible, write /delan/predicted_currents, /delan/external_torque, "
                       "/delan/collision_residual, /delan/collision and /delan/wrench (plus the inputs) into OUT and "
                       "report accuracy, external torque, collisions and throughput.\n\nexamples:\n"
                       "  delan replay run.mcap --model model.pt --out out/replay.mcap "
                       "--report out/replay.json\n"
                       "  delan replay run.mcap --model nominal --out out/nominal.mcap --plots out/plots",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", type=existing_path, help="input bag (.mcap, rosbag2 directory)")
    p.add_argument("--model", type=_model_arg, required=True,
                   help="model file (.pt), overlay (.yaml, delan diagnose --write-overlay) or 'nominal'")
    p.add_argument("--out", type=Path, required=True, help="output bag (.mcap or rosbag2 directory)")
    p.add_argument("--report", type=Path, help="report JSON")
    p.add_argument("--plots", type=Path, help="folder for plots (PNG)")
    p.add_argument("--robot", "--ur-type", dest="robot", default=None,
                   help="robot name (default: the model's; with --model nominal the bag's, else "
                   "ur10e)")
    p.add_argument("--params", "--params-file", dest="params", type=existing_path, default=None,
                   help="estimator params YAML (default: params/estimator.yaml; its *_topic names "
                   "are the bag's input topics)")
    topic_args(p, params_file=False)
    p.add_argument("--outputs-only", action="store_true",
                   help="write only the four output topics, not the inputs")
    p.add_argument("--effort-is", choices=["current", "torque"], default=None,
                   help="what /joint_states effort holds (default: the params file's effort_is)")
    p.add_argument("--payload-mass", type=float, default=None, help="payload [kg] on the flange")
    p.add_argument("--payload-com", type=float, nargs=3, default=None, metavar="M",
                   help="payload centre of mass [m] in tool0")
    p.set_defaults(handler=_run_replay)


def _run_replay(args: argparse.Namespace) -> int:
    from delan_ros.estimation.core import EstimatorConfig
    from delan_ros.estimation.replay import format_summary, replay
    from delan_ros.data.wrench_frame import frames_from_params
    from delan_ros.models.fast import keep_heap_memory

    keep_heap_memory()  # a batch program: let glibc keep the batch memory (as the node does)
    params = estimator_params(args.params)
    for key, value in (("effort_is", args.effort_is), ("payload_mass", args.payload_mass),
                       ("payload_com", args.payload_com)):
        if value is not None:
            params[key] = value
    try:
        config = EstimatorConfig.from_params(params)
    except (ValueError, TypeError) as error:
        raise CommandError(f"{args.params or 'params/estimator.yaml'}: {_one_line(error)}") from None

    name = args.robot
    if name is None and args.model == "nominal":  # no model to take it from: the bag's
        from delan_ros.data.bags import read_bag_metadata

        name = read_bag_metadata(args.bag).get("robot")
    robot = robot_params(name)  # resolved once, passed as a value
    result = replay(args.bag, args.model, args.out, robot=robot, config=config,
                    report_path=args.report, plots=args.plots, with_inputs=not args.outputs_only,
                    topics=bag_topics(args), frames=frames_from_params(params),
                    keep_output=False)  # streamed: the memory does not grow with the bag
    print(format_summary(result.report))
    if args.report is not None:
        print(f"report: {args.report}")
    return 0


def _add_diagnose(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("diagnose", help="sim-to-real gap analysis: what the nominal model gets wrong")
    p.add_argument("bags", nargs="+", type=existing_path, help="measured bags")
    bag_robot_arg(p)
    p.add_argument("--report", type=Path, required=True, help="report JSON (CONTRACT section 5)")
    p.add_argument("--plots", type=Path, help="folder for plots")
    p.add_argument("--write-overlay", type=Path, help="write the extended model as a params overlay")
    p.add_argument("--extends", type=existing_path, help="diagnose against nominal + this overlay")
    p.add_argument("--model", type=existing_path,
                   help="also compare a learned model (how much of the gap physics explains)")
    topic_args(p)
    p.description = ("Compare measured currents with the nominal model, name what it gets wrong "
                     "(CONTRACT section 6 effects), extend the model and measure the gain on held-out "
                     "blocks. Also writes REPORT.md next to the report.\n\nexamples:\n"
                     "  delan diagnose run.mcap --report diag.json --plots plots/ "
                     "--write-overlay ext.yaml   (the robot the bag records)\n"
                     "  delan diagnose load.mcap --robot ur10e --report diag2.json --extends ext.yaml")
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.set_defaults(handler=_run_diagnose)


def _run_diagnose(args: argparse.Namespace) -> int:
    from delan_ros.diagnose.command import run_diagnose
    from delan_ros.diagnose.report import markdown_summary

    robot = robot_params(bags_robot(args.bags, args.robot))  # resolved once, passed as a value
    report = run_diagnose(args.bags, robot, topics=bag_topics(args), frames=bag_frames(args),
                          report=args.report, plots=args.plots, overlay_out=args.write_overlay,
                          extends=args.extends, model=args.model).report
    print(markdown_summary(report))
    print(f"report: {args.report}" + (f", plots: {args.plots}" if args.plots else "")
          + (f", overlay: {args.write_overlay}" if args.write_overlay else ""))
    return 0


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="inference speed benchmark (one CPU thread)",
                       description="Time the inference of the models of Table 1 on one CPU thread: "
                       "per sample at batch 1 (the estimator's case) and at larger batches, with the "
                       "analytic derivatives the estimator uses, plus training throughput; writes a "
                       "JSON report and prints a table (docs/models.md has measured numbers).\n\n"
                       "examples:\n  delan bench --report out/bench.json\n"
                       "  delan bench --models delan-motor delan-mkf --no-training --report "
                       "out/bench.json", formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--report", type=Path, required=True, help="report JSON")
    p.add_argument("--models", nargs="+", default=None, help="models to time (default: all ten)")
    p.add_argument("--seconds", type=positive_float, default=0.5, help="time per measurement")
    p.add_argument("--no-training", action="store_true", help="skip the training throughput")
    p.set_defaults(handler=_run_bench)


def _run_bench(args: argparse.Namespace) -> int:
    import json

    from delan_ros.data.outputs import check_writable, write_text_atomic
    from delan_ros.models.bench import format_report
    from delan_ros.training.bench import run_bench

    check_writable(args.report)  # before the minutes of timing
    report = run_bench(args.models, min_seconds=args.seconds, training=not args.no_training)
    write_text_atomic(args.report, json.dumps(report, indent=2))
    print(format_report(report))
    print(f"wrote {args.report}")
    return 0


# -- reproduce ----------------------------------------------------------------------------------
def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reproduce", help="the seed paper's experiments (Tables 2, 4, 5, Figs 5-10) on Ray",
                       description="Regenerate the paper's tables and figures beside its numbers, each model "
                       "as the paper describes it and as delan_ros ships it; cells run as Ray tasks and are "
                       "cached (a rerun computes only what changed). See docs/reproduce.md.\n\nexamples:\n"
                       "  delan reproduce --quick --out rep/\n"
                       "  delan reproduce --medium --only fig7,table5 --out rep_medium/",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", dest="sizes", action="store_const", const="quick",
                      help="74 cells, 40 x 6 s of data each: about 16 CPU-min, 10 min on 2 idle cores (default)")
    size.add_argument("--full", dest="sizes", action="store_const", const="full",
                      help="the paper's sizes (200 trajectories x 8 s; a cluster job)")
    size.add_argument("--medium", dest="sizes", action="store_const", const="medium",
                      help="3x the quick data, bigger nets (hours for all nine on 2 cores; use with --only)")
    size.add_argument("--headline", dest="sizes", action="store_const", const="headline",
                      help="the cells that carry the paper's claims (Tables 2, 4, Figs 7, 8) at the paper's "
                      "sizes: about 3 h on 2 cores, resumable (docs/reproduce.md)")
    size.add_argument("--ci", dest="sizes", action="store_const", const="ci", help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, required=True, help="output folder (results.json, results.md, PNGs)")
    p.add_argument("--only", default=None, help="comma-separated experiments, e.g. fig7,table5 (default all)")
    p.add_argument("--address", default=None, help="Ray cluster address to join (default: a local Ray)")
    p.add_argument("--workers", type=int, default=2, help="CPUs of the local Ray (default 2)")
    p.add_argument("--cache", type=Path, default=None, help="result cache folder (default OUT/cache)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--report-only", action="store_true",
                   help="write the report from the cached cells only (missing cells reported as missing)")
    p.set_defaults(handler=_run_reproduce, sizes="quick")


def _run_reproduce(args: argparse.Namespace) -> int:
    from delan_ros.reproduce.run import reproduce

    try:
        done = reproduce(args.out, sizes=args.sizes, only=args.only, address=args.address,
                         workers=args.workers, cache_dir=args.cache, progress=not args.no_progress,
                         compute=not args.report_only)
    except RuntimeError as error:  # no Ray, a cluster that cannot be reached
        raise CommandError(str(error)) from error
    grid = done["grid"]
    print(f"{grid['cells']} cells ({grid['cached']} cached, {grid['computed']} computed, "
          f"{grid['failed']} failed{', ' + str(grid['missing']) + ' missing' if grid['missing'] else ''}) "
          f"in {done['wall_s']:.0f} s; wrote {args.out / 'results.json'}, "
          f"{args.out / 'results.md'} and {len(done['figures'])} figures")
    return 1 if grid["failed"] or grid["missing"] else 0


VERBS: list[Callable[[argparse._SubParsersAction], None]] = [
    _add_import, _add_info, _add_simulate, _add_train, _add_evaluate, _add_calibrate, _add_replay,
    _add_diagnose,
    _add_bench, *ROBOT_VERBS, _add_reproduce,
]


def build_parser() -> argparse.ArgumentParser:
    """The ``delan`` argument parser with every verb."""
    parser = argparse.ArgumentParser(prog="delan", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for add in VERBS:
        add(sub)
    return parser


def _one_line(error: BaseException) -> str:
    """The message of ``error`` on one line (YAML and OS errors span several)."""
    return " ".join(str(error).split()) or type(error).__name__


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``delan``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 0
    try:
        return int(args.handler(args))
    except (CommandError, ValueError, FileNotFoundError, OSError) as error:
        print(f"ERROR: {_one_line(error)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
