"""What else acts at rest and at reversals on the real UR10e: one number (and a panel) per hypothesis.

Residual = measured - predicted current of a model trained on the ``train`` split (``--model``), on
held-out data: the static poses p1-p10, test_ptp, test_same and the joint-wise runs (none of them in
``train``). The hypotheses of issue 19 (docs/models.md, "What else acts at rest"):

a. **gravity at poses the training never held**: a linear-in-parameters gravity (Pinocchio's joint
   torque regressor of the chain, every link's ten parameters, + viscous / Coulomb / offset /
   armature per joint) fitted by least squares on ``train`` against the DeLaN model at the static
   poses; the model's own network gravity (g - g_prior) there; and the controller's own command
   (the logs' target current) at the same poses;
b. **friction hold band**: is the current at rest the value at the end of the deceleration? (each
   stop of a joint followed by >= 1.5 s of rest: residual at the end of the deceleration, 0.1 s
   later, and the final holding level; the same for measured - target current);
c. **position-dependent friction / cogging**: residual of the moving joint at low speed in the
   joint-wise runs (0.005-0.2 rad/s) against harmonics of the joint and the motor angle (fit on one half, scored on
   the other);
d. **gear elasticity / settling**: how fast the current settles after a stop (share of the step
   gone within 0.1 s, and the time to 63 %);
e. **timing**: the shift of the prediction (samples) that maximises R² on test_ptp and around stops.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_standstill_sources.py --shared ../shared \
        --model trained_models/ur10e_delan_motor.pt --figures docs/figures --report /tmp/sources.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from delan_ros.data.datasets import load_dataset, standard_split  # noqa: E402
from delan_ros.data.outputs import save_figure  # noqa: E402
from delan_ros.models.inference import load_model  # noqa: E402
from delan_ros.models.terms.inertial import regressor_batch  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from delan_ros.training.evaluation import predict_dataset  # noqa: E402

STILL = 0.01  # |qd| below this [rad/s]: the joint stands
JOINTS = ("base", "shoulder", "elbow", "wrist 1", "wrist 2", "wrist 3")


def _runs(ds) -> list[np.ndarray]:
    return [np.flatnonzero(ds.trajectory == t) for t in np.unique(ds.trajectory)]


def _r2(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    return 1 - ((measured - predicted) ** 2).sum(0) / ((measured - measured.mean(0)) ** 2).sum(0)


def _rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.sqrt((np.asarray(x) ** 2).mean(axis))


def regressor_columns(robot, ds) -> np.ndarray:
    """(N, n, 10 n + 4 n): the chain's joint-torque regressor and per joint viscous, Coulomb, offset, armature."""
    Y = regressor_batch(robot, ds.q, ds.qd, ds.qdd)
    n = ds.q.shape[1]
    F = np.zeros((ds.q.shape[0], n, 4 * n))
    for j in range(n):
        F[:, j, 4 * j:4 * j + 4] = np.stack([ds.qd[:, j], np.tanh(ds.qd[:, j] / 0.01), np.ones(ds.q.shape[0]),
                                             ds.qdd[:, j]], -1)
    return np.concatenate([Y, F], 2)


def fit_regressor_model(robot, ds, ridge: float = 1e-3) -> np.ndarray:
    """Least squares (unit-RMS columns, small ridge) of the current on :func:`regressor_columns`."""
    gain = robot.drive_gain
    w = 1 / ds.current.std(0)
    A = (regressor_columns(robot, ds) / gain[None, :, None] * w[None, :, None]).reshape(-1, 14 * ds.q.shape[1])
    scale = np.linalg.norm(A, axis=0) + 1e-12
    k = A.shape[1]
    x = np.linalg.lstsq(np.vstack([A / scale, ridge * np.eye(k)]),
                        np.concatenate([(ds.current * w).reshape(-1), np.zeros(k)]), rcond=None)[0]
    return x / scale


def raw_log(path: Path) -> np.ndarray:
    """The 31 columns of a shared/data CSV, corrupt rows dropped (as the importer does, simpler)."""
    d = np.genfromtxt(path, delimiter=",", invalid_raise=False)
    return d[np.all(np.isfinite(d), 1) & (np.abs(d).max(1) < 1e4)]


def gravity_hypothesis(robot, model, data: dict, static_files: list[Path]) -> dict:
    """(a): structured gravity, the network's gravity and the controller's command at the static poses."""
    ds_tr = data["train"][0]
    x = fit_regressor_model(robot, ds_tr)
    out: dict = {}
    ds, res, _ = data["static"]
    pred_ls = regressor_columns(robot, ds) @ x / robot.drive_gain
    res_ls = ds.current - pred_ls
    for name in ("test_same", "test_ptp"):
        d = data[name][0]
        out[f"regressor_model_{name}_r2_mean"] = float(_r2(d.current, regressor_columns(robot, d) @ x
                                                           / robot.drive_gain).mean())
    # the model's network gravity at the static poses (the part the networks add to the prior)
    net_g = []
    for idx in _runs(ds):
        model.reset_state()
        p = model.predict(ds.q[idx], ds.qd[idx], ds.qdd[idx])
        net_g.append((p.tau_gravity - model.prior_model.gravity_batch(ds.q[idx])) / model.drive_gain)
    net_g = np.concatenate(net_g)
    pose_model = np.array([res[i].mean(0) for i in _runs(ds)])
    pose_ls = np.array([res_ls[i].mean(0) for i in _runs(ds)])
    controller = []
    for path in static_files:  # measured - target current (the controller's own command)
        d = raw_log(path)
        controller.append((d[:, 13:19] - d[:, 19:25]).mean(0))
    controller = np.array(controller)
    out.update({
        "static_rmse_model": _rms(res).tolist(),
        "static_rmse_regressor_model": _rms(res_ls).tolist(),
        "static_rmse_model_without_network_gravity": _rms(res + net_g).tolist(),
        "static_rms_network_gravity": _rms(net_g).tolist(),
        "static_rms_measured_minus_target_current": _rms(controller).tolist(),
        "corr_pose_means_model_vs_regressor_model": float(np.corrcoef(pose_model.ravel(), pose_ls.ravel())[0, 1]),
        "corr_pose_means_model_vs_measured_minus_target": float(np.corrcoef(pose_model.ravel(),
                                                                            controller.ravel())[0, 1]),
        "_pose_means": {"model": pose_model, "regressor": pose_ls, "controller": controller},
    })
    return out


def stop_events(ds, res: np.ndarray, rest: int = 150) -> list[dict]:
    """Per joint, every stop (|qd| falls below STILL) followed by >= ``rest`` samples of that joint at rest."""
    events = []
    for idx in _runs(ds):
        for j in range(ds.q.shape[1]):
            moving = np.abs(ds.qd[idx, j]) > STILL
            k = 3
            while k < len(idx) - rest:
                if moving[k - 1] and not moving[k:k + rest].any():
                    e = k
                    while e < len(idx) and not moving[e]:
                        e += 1
                    r = res[idx, j]
                    events.append({"joint": j, "end_of_deceleration": float(r[k - 3:k].mean()),
                                   "after_0_1s": float(r[k + 5:k + 15].mean()),
                                   "final": float(r[e - 50:e].mean()),
                                   "trace": r[k:min(e, k + 500)] - r[e - 50:e].mean()})
                    k = e
                k += 1
    return events


def hold_band_hypothesis(events: list[dict]) -> dict:
    """(b) and (d): does the holding level equal the residual at the end of the deceleration, how fast it settles."""
    out = {}
    for j, name in enumerate(JOINTS):
        ev = [e for e in events if e["joint"] == j]
        if len(ev) < 3:
            continue
        end = np.array([e["end_of_deceleration"] for e in ev])
        early = np.array([e["after_0_1s"] for e in ev])
        final = np.array([e["final"] for e in ev])
        step = early - final
        traces = [np.abs(e["trace"]) for e in ev if len(e["trace"]) >= 300 and abs(e["trace"][:10].mean()) > 0.02]
        tau = gone_0_1 = None
        if traces:
            m = np.mean([t[:300] for t in traces], 0)
            start = m[:3].mean()
            below = np.flatnonzero(m < start / np.e)
            tau = float(below[0] * 0.01) if len(below) else None
            gone_0_1 = float(1 - m[8:12].mean() / start)
        out[name] = {"stops": len(ev), "rms_final": float(_rms(final)),
                     "rms_final_minus_end_of_deceleration": float(_rms(final - end)),
                     "rms_final_minus_0_1s_after": float(_rms(step)),
                     "corr_final_vs_end_of_deceleration": float(np.corrcoef(final, end)[0, 1]),
                     "settling_time_63pct_s": tau, "share_settled_within_0_1s": gone_0_1}
    return out


def cogging_hypothesis(robot, ds, res: np.ndarray, train=None, harmonics: int = 4, block: int = 100) -> dict:
    """(c): residual of the moving joint at 0.005-0.2 rad/s vs harmonics of the joint and motor angle.

    Fitted (with the direction of motion and an offset, small ridge) on alternate 1 s blocks of the
    low-speed samples and scored on the others, as the share of the residual variance left by the
    direction-and-offset fit alone that the harmonics explain; with ``train`` = (dataset, residual),
    also fitted on the low-speed samples of the train split and scored on the whole joint-wise run.
    """
    out = {}
    gear = robot.params.gear_ratio

    def columns(q, qd, j, motor):
        angle = gear[j] * q if motor else q
        return np.stack([np.ones(len(q)), np.sign(qd)] + [f(k * angle) for k in range(1, harmonics + 1)
                                                          for f in (np.sin, np.cos)], 1)
    for j, idx in enumerate(_runs(ds)):  # run j moves joint j
        slow = (np.abs(ds.qd[idx, j]) > 0.005) & (np.abs(ds.qd[idx, j]) < 0.2)
        sel = idx[slow]
        fit_half = (np.flatnonzero(slow) // block) % 2 == 0
        row: dict = {"samples": int(len(sel))}
        if len(sel) < 100 or fit_half.all() or not fit_half.any():
            out[JOINTS[j]] = row
            continue
        for label, angle in (("joint_angle", ds.q[sel, j]), ("motor_angle", gear[j] * ds.q[sel, j])):
            cols = [np.ones(len(sel)), np.sign(ds.qd[sel, j])]
            cols += [f(k * angle) for k in range(1, harmonics + 1) for f in (np.sin, np.cos)]
            A, y = np.stack(cols, 1), res[sel, j]
            ridge = 1e-2 * np.sqrt(fit_half.sum()) * np.eye(A.shape[1])
            w = np.linalg.lstsq(np.vstack([A[fit_half], ridge]), np.r_[y[fit_half], np.zeros(A.shape[1])],
                                rcond=None)[0]
            w0 = np.linalg.lstsq(A[fit_half, :2], y[fit_half], rcond=None)[0]
            left, left0 = y[~fit_half] - A[~fit_half] @ w, y[~fit_half] - A[~fit_half, :2] @ w0
            row[f"{label}_share_explained_held_out"] = float(1 - (left ** 2).mean() / (left0 ** 2).mean())
            if train is not None:  # fitted on train, scored on this run
                tds, tres = train
                ts = (np.abs(tds.qd[:, j]) > 0.005) & (np.abs(tds.qd[:, j]) < 0.2)
                At = columns(tds.q[ts, j], tds.qd[ts, j], j, label == "motor_angle")
                w = np.linalg.lstsq(At, tres[ts, j], rcond=None)[0]
                w0 = np.linalg.lstsq(At[:, :2], tres[ts, j], rcond=None)[0]
                left, left0 = y - A @ w, y - A[:, :2] @ w0
                row[f"{label}_share_explained_from_train"] = float(1 - (left ** 2).mean() / (left0 ** 2).mean())
        row["rms_residual_slow"] = float(_rms(res[sel, j]))
        out[JOINTS[j]] = row
    return out


def controller_at_stops(paths: list[Path], rest: int = 150) -> dict:
    """(b): after each stop of a joint, does the logged target current (the controller's command) move as
    the measured current does? RMS over stops of (0.1 s after the stop - final level), both signals."""
    steps: dict[int, list[tuple[float, float]]] = {j: [] for j in range(6)}
    for path in paths:
        d = raw_log(path)
        for j in range(6):
            moving = np.abs(d[:, 7 + j]) > STILL
            k = 3
            while k < len(d) - rest:
                if moving[k - 1] and not moving[k:k + rest].any():
                    e = k
                    while e < len(d) and not moving[e]:
                        e += 1
                    i, it = d[:, 13 + j], d[:, 19 + j]
                    steps[j].append((float(i[k + 5:k + 15].mean() - i[e - 50:e].mean()),
                                     float(it[k + 5:k + 15].mean() - it[e - 50:e].mean())))
                    k = e
                k += 1
    return {JOINTS[j]: {"stops": len(v), "rms_step_measured": float(_rms([a for a, _ in v])),
                        "rms_step_target_current": float(_rms([b for _, b in v]))}
            for j, v in steps.items() if v}


def timing_hypothesis(ds, pred: np.ndarray, shifts=range(-4, 5)) -> dict:
    """(e): mean R² of the prediction shifted by s samples (positive: the current lags the model)."""
    r2 = {}
    for s in shifts:
        m_all, p_all = [], []
        for idx in _runs(ds):
            i, p = ds.current[idx], pred[idx]
            if s > 0:
                i, p = i[s:], p[:-s]
            elif s < 0:
                i, p = i[:s], p[-s:]
            m_all.append(i)
            p_all.append(p)
        m, p = np.concatenate(m_all), np.concatenate(p_all)
        r2[s] = float(_r2(m, p).mean())
    best = max(r2, key=r2.get)
    return {"r2_by_shift": r2, "best_shift_samples": int(best), "gain_at_best": r2[best] - r2[0]}


def figure(path: Path, grav: dict, events: list[dict], timing: dict) -> None:
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.2))
    pm = grav["_pose_means"]
    for j in range(6):
        ax[0].scatter(pm["model"][:, j], pm["regressor"][:, j], s=14, color=f"C{j}", marker="o",
                      label=f"{JOINTS[j]}: regressor model" if j < 3 else None)
        ax[0].scatter(pm["model"][:, j], pm["controller"][:, j], s=14, color=f"C{j}", marker="x")
    lim = 1.1 * np.abs(pm["model"]).max()
    ax[0].plot([-lim, lim], [-lim, lim], "k:", lw=0.8)
    ax[0].set_xlabel("DeLaN residual at the pose [A]")
    ax[0].set_ylabel("o: regressor-gravity LS, x: measured - target [A]")
    ax[0].set_title("(a) static poses: one level for all models and the controller", fontsize=9)
    ax[0].legend(fontsize=7)
    for j in range(3):
        ev = [e for e in events if e["joint"] == j]
        ax[1].scatter([e["end_of_deceleration"] for e in ev], [e["final"] for e in ev], s=10,
                      color=f"C{j}", label=JOINTS[j])
    ax[1].plot([-1, 1], [-1, 1], "k:", lw=0.8)
    ax[1].set_xlabel("residual at the end of the deceleration [A]")
    ax[1].set_ylabel("final holding residual [A]")
    ax[1].set_title("(b) holding level vs the end of the deceleration", fontsize=9)
    ax[1].legend(fontsize=7)
    s = sorted(timing["r2_by_shift"])
    ax[2].plot(s, [timing["r2_by_shift"][k] for k in s], "o-")
    ax[2].set_xlabel("prediction shifted by [samples, 10 ms] (> 0: current lags)")
    ax[2].set_ylabel("test_ptp mean R²")
    ax[2].set_title("(e) timing: no lag", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("--figures", type=Path, default=Path("docs/figures"))
    parser.add_argument("--report", type=Path)
    args = parser.parse_args()
    root = args.shared / "data" / "ur10e_real"
    robot = load_robot("ur10e")
    model = load_model(args.model, robot="ur10e")
    static_files = [root / "validation_data" / f"ur-20_01_17-p{k}.csv" for k in range(1, 11)]
    files = {"train": standard_split("train", root), "test_same": standard_split("test_same", root),
             "test_ptp": standard_split("test_ptp", root), "static": static_files,
             "joint": sorted((root / "jointwise_motion").glob("*.csv"))}
    data = {}
    for name, paths in files.items():
        ds = load_dataset(paths, "ur10e")
        pred = predict_dataset(model, ds)
        data[name] = (ds, ds.current - pred, pred)
    report: dict = {"model": str(args.model)}
    grav = gravity_hypothesis(robot, model, data, static_files)
    events = [e for name in ("test_same", "test_ptp", "joint") for e in stop_events(data[name][0], data[name][1])]
    report["a_gravity"] = {k: v for k, v in grav.items() if not k.startswith("_")}
    report["b_d_hold_band_and_settling"] = hold_band_hypothesis(events)
    report["b_controller_at_stops"] = controller_at_stops([*files["test_same"], *files["test_ptp"], *files["joint"]])
    report["c_cogging"] = cogging_hypothesis(robot, data["joint"][0], data["joint"][1], data["train"][:2])
    report["e_timing_test_ptp"] = timing_hypothesis(data["test_ptp"][0], data["test_ptp"][2])
    report["e_timing_joint"] = timing_hypothesis(data["joint"][0], data["joint"][2])
    args.figures.mkdir(parents=True, exist_ok=True)
    figure(args.figures / "standstill_sources.png", grav, events, report["e_timing_test_ptp"])
    text = json.dumps(report, indent=1, default=float)
    if args.report:
        args.report.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
