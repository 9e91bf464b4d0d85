"""Where the remaining error of a trained model lies on the real UR10e (what limits test_same R2).

Residual = measured - predicted current of a model trained on the ``train`` split. Reports, per
joint: the white-noise floor of the current (variance of second differences / 6), the residual NMSE
per frequency band, the part at robot standstill (all |qd| < 0.01 rad/s for >= 0.5 s), upper
bounds for slow drift (residual minus a per-run offset or its own low-pass), and the held-out gain
of extra least-squares features fitted on the *train* residual and applied to the test splits
(current delay d * di/dt, jerk, the 20 Hz acceleration filter, presliding states at other lengths,
position harmonics, torque ripple at harmonics of the motor angle r q, load-dependent Coulomb and
viscous friction, Stribeck, the raw forward-difference acceleration that the rotor term uses).
docs/models.md quotes the result.

    OMP_NUM_THREADS=1 python bench/bench_residual_analysis.py --shared ../shared \
        [--model MODEL.pt] [--report R.json]
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_opening
from scipy.signal import butter, filtfilt

from delan_ros.data.datasets import load_dataset, standard_split
from delan_ros.models.inference import load_model
from delan_ros.models.motor import presliding_from_path
from delan_ros.robot import load_robot
from delan_ros.training.config import TrainConfig
from delan_ros.training.evaluation import dataset_motor_acceleration, predict_dataset
from delan_ros.training.trainer import train_model

SPLITS = ("train", "test_same", "test_ptp")
BANDS = ((0.0, 0.5), (0.5, 2.0), (2.0, 5.0), (5.0, 15.0), (15.0, 50.0))


def _per_run(ds, x, fn):
    out = np.empty_like(x)
    for tid in np.unique(ds.trajectory):
        s = ds.trajectory == tid
        out[s] = fn(x[s])
    return out


def _lowpass(x, fc, rate=100.0):
    return filtfilt(*butter(2, fc / (rate / 2)), x, axis=0, padlen=min(300, len(x) - 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--model", type=Path, help="trained model file (default: train delan-motor)")
    parser.add_argument("--report", type=Path)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    root = args.shared / "data" / "ur10e_real"
    dss = {n: load_dataset(standard_split(n, root), "ur10e") for n in SPLITS}
    if args.model:
        model = load_model(args.model, robot="ur10e")
    else:
        model = train_model(dss["train"], TrainConfig(model="delan-motor", progress=False),
                            load_robot("ur10e")).model
    res = {n: dss[n].current - predict_dataset(model, dss[n]) for n in SPLITS}
    var = {n: dss[n].current.var(0) for n in SPLITS}
    nm = lambda n, r: (r ** 2).mean(0) / var[n]  # noqa: E731
    rep: dict = {}
    for n in ("test_same", "test_ptp"):
        ds, r = dss[n], res[n]
        floor = np.mean([np.diff(ds.current[ds.trajectory == t], 2, axis=0).var(0) / 6
                         for t in np.unique(ds.trajectory)], 0) / var[n]
        bands = {f"{lo}-{hi} Hz": nm(n, _per_run(ds, r, lambda x, lo=lo, hi=hi: (
            x if hi >= 50 else _lowpass(x, hi)) - (_lowpass(x, lo) if lo > 0 else 0))).tolist()
            for lo, hi in BANDS}
        still = binary_opening(np.abs(ds.qd).max(1) < 0.01, np.ones(50, bool))
        part = ((r ** 2) * still[:, None]).sum(0) / len(ds) / var[n]
        drift = {"per-run offset": nm(n, _per_run(ds, r, lambda x: x - x.mean(0)))}
        for fc in (0.05, 0.1, 0.3):
            drift[f"< {fc} Hz"] = nm(n, _per_run(ds, r, lambda x, fc=fc: x - _lowpass(x, fc)))
        rep[n] = {"nmse": nm(n, r).tolist(), "r2_mean": float(1 - nm(n, r).mean()),
                  "noise_floor_nmse": floor.tolist(), "band_nmse": bands,
                  "standstill_samples": float(still.mean()), "standstill_nmse": part.tolist(),
                  "r2_mean_if_standstill_perfect": float(1 - (nm(n, r) - part).mean()),
                  "r2_mean_after_removing": {k: float(1 - v.mean()) for k, v in drift.items()}}
    # extra least-squares features: fitted per joint on the train residual, scored on the tests
    alt = {n: load_dataset(standard_split(n, root), "ur10e", cutoff_hz=20.0).qdd for n in SPLITS}
    z = {n: {d: presliding_from_path(dss[n].q, np.full(6, d), 1.5e-4, trajectory=dss[n].trajectory)
             for d in (0.001, 0.003, 0.01, 0.03, 0.1)} for n in SPLITS}
    grad = lambda n, x: _per_run(dss[n], x, lambda v: np.gradient(v, 0.01, axis=0))  # noqa: E731
    pred_rate = {n: grad(n, dss[n].current - res[n]) for n in SPLITS}
    jerk = {n: grad(n, dss[n].qdd) for n in SPLITS}
    robot = load_robot("ur10e")
    r = np.asarray(robot.params.gear_ratio, dtype=float)
    tau_rb = {n: robot.rnea_batch(dss[n].q, dss[n].qd, dss[n].qdd) for n in SPLITS}
    a_hf = {n: dataset_motor_acceleration(dss[n]) - dss[n].qdd for n in SPLITS}
    sat = lambda n, j: np.tanh(dss[n].qd[:, j] / 0.02)  # noqa: E731
    features = {
        "delay d*di/dt": lambda n, j: [pred_rate[n][:, j]],
        "jerk": lambda n, j: [jerk[n][:, j]],
        "qdd filter 20 Hz": lambda n, j: list((alt[n] - dss[n].qdd).T),
        "presliding 1-100 mrad": lambda n, j: [z[n][d][:, j] for d in z[n]],
        "position harmonics": lambda n, j: [f(k * dss[n].q[:, i]) for i in range(6) for k in (1, 2)
                                            for f in (np.sin, np.cos)],
        "motor-angle ripple k r q, k = 1, 2": lambda n, j: [f(k * r[j] * dss[n].q[:, j]) for k in (1, 2)
                                                           for f in (np.sin, np.cos)],
        "load-dependent Coulomb + viscous": lambda n, j: [
            np.abs(tau_rb[n][:, j]) * sat(n, j) * (dss[n].qd[:, j] * tau_rb[n][:, j] >= 0),
            np.abs(tau_rb[n][:, j]) * sat(n, j) * (dss[n].qd[:, j] * tau_rb[n][:, j] < 0),
            np.abs(tau_rb[n][:, j]) * dss[n].qd[:, j]],
        "Stribeck v_s = 0.01-0.3 rad/s": lambda n, j: [
            np.exp(-(dss[n].qd[:, j] / vs) ** 2) * np.tanh(dss[n].qd[:, j] / 0.002)
            for vs in (0.01, 0.03, 0.1, 0.3)],
        "raw forward-difference acceleration": lambda n, j: [a_hf[n][:, j]],
    }
    rep["ls_features"] = {}
    for name, cols in features.items():
        out = {s: [] for s in SPLITS}
        for j in range(6):
            x, *_ = np.linalg.lstsq(np.stack(cols("train", j), 1), res["train"][:, j], rcond=None)
            for s in SPLITS:
                e = res[s][:, j] - np.stack(cols(s, j), 1) @ x
                out[s].append(float((e ** 2).mean() / var[s][j]))
        rep["ls_features"][name] = {s: float(1 - np.mean(v)) for s, v in out.items()}
        if name == "delay d*di/dt":
            rep["fitted_delay_s"] = [float(-np.linalg.lstsq(np.stack(cols("train", j), 1),
                                                             res["train"][:, j], rcond=None)[0][0])
                                     for j in range(6)]
    text = json.dumps(rep, indent=1)
    print(text)
    if args.report:
        args.report.write_text(text)


if __name__ == "__main__":
    main()
