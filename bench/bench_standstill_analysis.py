"""What acts at rest on the real UR10e: the standstill error of a trained model, with one figure per finding.

Residual = measured - predicted current of a model trained on the ``train`` split, on held-out data:
the static poses p1-p10 of validation_data (the arm at rest for 8-14 s from the first sample), the
ptp run (test_ptp), test_same and the joint-wise runs. Findings (docs/models.md, "What acts at rest"):

1. ``standstill_static_poses.png``: at each static pose the residual is a constant per pose, inside
   the model's Coulomb band (a holding current set by the motion before the recording);
2. ``standstill_relaxation.png``: after a stop the holding current relaxes over 1-3 s, by an amount
   of either sign that neither the direction of the last motion nor the current before the stop
   predicts;
3. ``standstill_direction.png``: the standstill residual against the direction the joint arrived from;
4. ``standstill_hysteresis.png``: friction current against the travel since the last reversal (joint-wise
   runs), with Dahl curves of several lengths x0 (what chooses the memory law);
5. ``standstill_static_spectrum.png``: the spectrum of the residual at rest (no controller dither line);

and the held-out gain of standstill features (Dahl states of several lengths, Maxwell-slip elements,
a Dahl state relaxing in time, gravity-proportional holding) fitted on the train residual.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_standstill_analysis.py --shared ../shared \
        --model trained_models/ur10e_delan_motor.pt --figures docs/figures --report /tmp/still.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import welch  # noqa: E402

from delan_ros.data.datasets import load_dataset, standard_split  # noqa: E402
from delan_ros.data.outputs import save_figure  # noqa: E402
from delan_ros.models.inference import load_model  # noqa: E402
from delan_ros.models.networks import softplus  # noqa: E402
from delan_ros.training.evaluation import predict_dataset  # noqa: E402

STILL = 0.01  # |qd| below this [rad/s]: the joint stands
JOINTS = ("base", "shoulder", "elbow", "wrist 1", "wrist 2", "wrist 3")


def _runs(ds):
    return [np.flatnonzero(ds.trajectory == t) for t in np.unique(ds.trajectory)]


def coulomb_band(model) -> np.ndarray:
    """The model's Coulomb level r T_c / gain [A] per joint (mean of T_dir and T_rev)."""
    P = model.P
    r = P["gear"] * np.exp(P["log_r"])
    t = 0.5 * (softplus(np, P["mf_tdir_raw"]) + softplus(np, P["mf_trev_raw"])) * P["mf_t_scale"]
    return r * t / model.drive_gain


def static_poses(model, ds, res, figures: Path) -> dict:
    band = coulomb_band(model)
    means = np.array([res[i].mean(0) for i in _runs(ds)])
    within = np.sqrt(sum(((res[i] - res[i].mean(0)) ** 2).sum(0) for i in _runs(ds)) / len(res))
    corr = np.array([[np.corrcoef(ds.q[i, j] - ds.q[i, j].mean(), res[i, j])[0, 1]
                      if np.ptp(ds.q[i, j]) > 0 else 0.0 for j in range(6)] for i in _runs(ds)])
    fig, ax = plt.subplots(1, 6, figsize=(18, 3.2))
    for j in range(6):
        ax[j].bar(np.arange(1, 11), means[:, j], color="C0")
        ax[j].axhspan(-band[j], band[j], color="C1", alpha=0.2, label="±Coulomb level of the model")
        ax[j].set_title(f"{JOINTS[j]}: RMSE {np.sqrt((res[:, j] ** 2).mean()):.3f} A")
        ax[j].set_xlabel("pose")
    ax[0].set_ylabel("mean residual at the pose [A]")
    ax[0].legend(fontsize=7)
    fig.suptitle("Static poses p1-p10: the residual is one holding current per pose, inside the friction band")
    fig.tight_layout()
    save_figure(fig, figures / "standstill_static_poses.png", dpi=80)
    plt.close(fig)
    return {"rmse": np.sqrt((res ** 2).mean(0)).tolist(), "rmse_within_pose": within.tolist(),
            "pose_mean_residual": means.tolist(), "coulomb_band": band.tolist(),
            "inside_band_fraction": (np.abs(means) <= band).mean(0).tolist(),
            "max_abs_corr_residual_vs_position_flicker": np.abs(corr).max(0).tolist()}


def stop_events(ds, res, pred, min_rest: int = 150) -> list[dict]:
    """Per joint, every stop of the whole arm followed by >= min_rest samples with every joint at rest."""
    events = []
    for idx in _runs(ds):
        moving = (np.abs(ds.qd[idx]) > STILL).any(1)
        k = 1
        while k < len(idx) - min_rest:
            if moving[k - 1] and not moving[k:k + min_rest].any():
                e = k
                while e < len(idx) and not moving[e]:
                    e += 1
                for j in range(6):
                    cur = ds.current[idx, j]
                    v = ds.qd[idx[:k], j]
                    last = np.flatnonzero(np.abs(v) > STILL)
                    events.append({"joint": j, "sign": float(np.sign(v[last[-1]])) if len(last) else 0.0,
                                   "relax": float(cur[k + 5:k + 15].mean() - cur[e - 50:e].mean()),
                                   "before": float(cur[k - 10:k - 3].mean()),
                                   "trace": (cur[k:min(e, k + 800)] - cur[e - 50:e].mean()).tolist(),
                                   "res_end": float(res[idx[e - 50:e], j].mean())})
                k = e
            k += 1
    return events


def relaxation(events: list[dict], figures: Path) -> dict:
    fig, ax = plt.subplots(1, 6, figsize=(18, 3.2))
    out = {}
    for j in range(6):
        ev = [e for e in events if e["joint"] == j and e["sign"] != 0]
        for e in ev:
            t = np.arange(len(e["trace"])) * 0.01
            ax[j].plot(t, e["trace"], lw=0.5, color="C0" if e["sign"] > 0 else "C3")
        ax[j].set_title(JOINTS[j])
        ax[j].set_xlabel("time since the stop [s]")
        A = np.array([e["relax"] for e in ev])
        s = np.array([e["sign"] for e in ev])
        b = np.array([e["before"] for e in ev])
        out[JOINTS[j]] = {"events": len(ev), "relax_std": float(A.std()),
                          "relax_mean_after_positive": float(A[s > 0].mean()) if (s > 0).any() else None,
                          "relax_mean_after_negative": float(A[s < 0].mean()) if (s < 0).any() else None,
                          "corr_relax_vs_current_before": float(np.corrcoef(A, b)[0, 1]) if len(ev) > 2 else None}
    ax[0].set_ylabel("current - final holding current [A]")
    fig.suptitle("After a stop (blue: arrived moving +, red: -): the holding current relaxes over 1-3 s, "
                 "by an amount of either sign")
    fig.tight_layout()
    save_figure(fig, figures / "standstill_relaxation.png", dpi=80)
    plt.close(fig)
    return out


def direction(data: dict, figures: Path) -> dict:
    fig, ax = plt.subplots(1, 6, figsize=(18, 3.2))
    out = {}
    for j in range(6):
        groups, labels = [], []
        for name, (ds, res) in data.items():
            for idx in _runs(ds):
                still = np.abs(ds.qd[idx, j]) < STILL
                moved = np.abs(ds.qd[idx, j]) > 0.02
                last = np.where(moved, np.sign(ds.qd[idx, j]), 0.0)
                last = np.maximum.accumulate(np.where(last != 0, np.arange(len(idx)), -1))
                sign = np.where(last >= 0, np.sign(ds.qd[idx, j])[np.maximum(last, 0)], 0.0)
                for sg in (-1, 1):
                    sel = still & (sign == sg)
                    if sel.sum() > 20:
                        groups.append(res[idx[sel], j])
                        labels.append(f"{name[5:] or name}{'+' if sg > 0 else '-'}")
        ax[j].boxplot(groups, showfliers=False)
        ax[j].set_xticks(range(1, len(labels) + 1), labels, rotation=90, fontsize=6)
        ax[j].set_title(JOINTS[j])
        out[JOINTS[j]] = {lab: float(np.median(g)) for lab, g in zip(labels, groups)}
    ax[0].set_ylabel("standstill residual [A]")
    fig.suptitle("Standstill residual by the direction the joint arrived from (per run)")
    fig.tight_layout()
    save_figure(fig, figures / "standstill_direction.png", dpi=80)
    plt.close(fig)
    return out


def hysteresis(model, ds, res, pred, figures: Path) -> dict:
    """Measured and predicted current, signed by the new direction, against the travel since each turn."""
    fig, ax = plt.subplots(1, 6, figsize=(18, 3.2))
    out = {}
    for j in range(6):
        idx = _runs(ds)[j]  # run j moves joint j
        dq = np.abs(np.diff(ds.q[idx, j], prepend=ds.q[idx[0], j]))
        sgn = np.where(np.abs(ds.qd[idx, j]) > STILL, np.sign(ds.qd[idx, j]), 0.0)
        pos = np.maximum.accumulate(np.where(sgn != 0, np.arange(len(idx)), 0))
        last = sgn[pos]  # direction of the last motion (0 before the first)
        turns = [k for k in range(1, len(idx)) if last[k] != last[k - 1] and last[k - 1] != 0]
        for a, b in zip(turns, turns[1:] + [len(idx)]):
            x = np.cumsum(dq[a:b])[:300] * 1e3
            ax[j].plot(x, (ds.current[idx[a:b], j] * last[a])[:300], lw=0.5, color="C0")
            ax[j].plot(x, (pred[idx[a:b], j] * last[a])[:300], lw=0.5, color="C1")
        ax[j].set_xscale("symlog", linthresh=1.0)
        ax[j].set_title(f"{JOINTS[j]} ({len(turns)} turns)")
        ax[j].set_xlabel("travel since the turn [mrad]")
        out[JOINTS[j]] = {"turns": len(turns)}
    ax[0].set_ylabel("current x new direction [A]")
    fig.suptitle("Joint-wise runs: measured (blue) and predicted (orange) current against the travel since each turn")
    fig.tight_layout()
    save_figure(fig, figures / "standstill_hysteresis.png", dpi=80)
    plt.close(fig)
    return out


def spectrum(ds, res, figures: Path) -> dict:
    fig, ax = plt.subplots(1, 1, figsize=(7, 3.5))
    out = {}
    for j in range(6):
        ps = []
        for idx in _runs(ds):
            f, p = welch(res[idx, j] - res[idx, j].mean(), fs=ds.rate_hz, nperseg=256)
            ps.append(p)
        p = np.mean(ps, 0)
        ax.semilogy(f, p, lw=0.8, label=JOINTS[j])
        out[JOINTS[j]] = {"peak_hz": float(f[np.argmax(p[1:]) + 1]),
                          "peak_over_median": float(p[1:].max() / np.median(p[1:])),
                          "share_below_1hz": float(p[f < 1].sum() / p.sum())}
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD of the residual at rest [A²/Hz]")
    ax.legend(fontsize=7)
    ax.set_title("Static poses: residual spectrum (pose mean removed)")
    fig.tight_layout()
    save_figure(fig, figures / "standstill_static_spectrum.png", dpi=80)
    plt.close(fig)
    return out


def _features(ds, robot) -> dict[str, np.ndarray]:
    """Candidate standstill features (N, n, k) of a dataset, each computed causally along its runs."""
    from delan_ros.models.motor import play_operator
    from delan_ros.models.terms.friction_memory import affine_scan, memory_state, path_increments

    start = np.r_[True, np.diff(ds.trajectory) != 0]
    played = play_operator(ds.q, 1.5e-4, trajectory=ds.trajectory)
    dq = path_increments(ds.q, 1.5e-4, ds.trajectory)
    dahl = lambda x0: memory_state(dq, np.full(6, x0), start)[0]  # noqa: E731
    def maxwell(w):  # one Maxwell-slip element of breakaway displacement w, normalised to [-1, 1]
        return (played - play_operator(played, w, trajectory=ds.trajectory)) / w
    def relaxing(x0, tau):  # Dahl state that also decays in time at exp(-dt / tau)
        A = np.exp(-np.abs(dq) / x0)
        decay = np.exp(-0.01 / tau)
        A[start] = 0.0
        return affine_scan(A * decay, (1 - A) * np.sign(dq) * decay)
    g = robot.gravity_batch(ds.q) / robot.params.drive_gain
    return {
        "Dahl, x0 = 2 mrad": dahl(2e-3)[..., None],
        "Dahl, x0 = 10 mrad": dahl(1e-2)[..., None],
        "Dahl bank, x0 = 2, 10, 30, 100 mrad": np.stack([dahl(x) for x in (2e-3, 1e-2, 3e-2, 1e-1)], -1),
        "Maxwell-slip, 6 elements 0.3-100 mrad": np.stack([maxwell(w) for w in
                                                          (3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)], -1),
        "Dahl relaxing in time, x0 = 0.5 mrad, tau = 1 s": relaxing(5e-4, 1.0)[..., None],
        "Dahl relaxing in time, x0 = 5 mrad, tau = 3 s": relaxing(5e-3, 3.0)[..., None],
        "gravity x rest (load-dependent holding)": (g * (1 - np.abs(np.tanh(ds.qd / 0.005))))[..., None],
    }


def feature_fits(data: dict, robot) -> dict:
    """Per joint least squares of the *train* residual on each feature set, scored held out."""
    feats = {name: _features(data[name][0], robot) for name in ("train", "test_same", "test_ptp", "static")}
    out = {}
    for key in feats["train"]:
        ds, res, _ = data["train"]
        W = [np.linalg.lstsq(feats["train"][key][:, j], res[:, j], rcond=None)[0] for j in range(6)]
        row = {}
        for name in ("test_same", "test_ptp", "static"):
            ds, res, _ = data[name]
            fit = np.stack([feats[name][key][:, j] @ W[j] for j in range(6)], 1)
            left = res - fit
            row[name] = {"r2_mean": float(np.mean(1 - (left ** 2).mean(0) / ds.current.var(0))),
                         "rmse": np.sqrt((left ** 2).mean(0)).tolist()}
        out[key] = row
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("--figures", type=Path, default=Path("docs/figures"))
    parser.add_argument("--report", type=Path)
    args = parser.parse_args()
    root = args.shared / "data" / "ur10e_real"
    model = load_model(args.model, robot="ur10e")
    files = {"test_same": standard_split("test_same", root), "test_ptp": standard_split("test_ptp", root),
             "train": standard_split("train", root),
             "static": [root / "validation_data" / f"ur-20_01_17-p{k}.csv" for k in range(1, 11)],
             "joint": sorted((root / "jointwise_motion").glob("*.csv"))}
    data = {}
    for name, paths in files.items():
        ds = load_dataset(paths, "ur10e")
        pred = predict_dataset(model, ds)
        data[name] = (ds, ds.current - pred, pred)
    args.figures.mkdir(parents=True, exist_ok=True)
    report = {"model": str(args.model)}
    ds, res, pred = data["static"]
    report["static_poses"] = static_poses(model, ds, res, args.figures)
    report["static_spectrum"] = spectrum(ds, res, args.figures)
    events = [e for name in ("train", "test_same", "test_ptp", "joint")
              for e in stop_events(data[name][0], data[name][1], data[name][2])]
    report["relaxation"] = relaxation(events, args.figures)
    report["direction"] = direction({k: data[k][:2] for k in ("test_same", "test_ptp", "joint")}, args.figures)
    report["hysteresis"] = hysteresis(model, *data["joint"], args.figures)
    from delan_ros.robot import load_robot

    for name in ("test_same", "test_ptp"):  # error before the first motion and after the last stop
        ds, res, _ = data[name]
        pre, post = np.zeros(6), np.zeros(6)
        for idx in _runs(ds):
            moving = np.abs(ds.qd[idx]).max(1) > STILL
            first, last = int(np.argmax(moving)), len(idx) - int(np.argmax(moving[::-1]))
            pre += (res[idx[:first]] ** 2).sum(0)
            post += (res[idx[last:]] ** 2).sum(0)
        var = ds.current.var(0) * len(ds)
        report[f"{name}_rest_at_ends"] = {"nmse_before_first_motion": (pre / var).tolist(),
                                          "nmse_after_last_stop": (post / var).tolist(),
                                          "mean_r2_if_both_zero": float(1 - np.mean(
                                              ((res ** 2).sum(0) - pre - post) / var))}
        print(name, {k: np.round(v, 4) for k, v in report[f"{name}_rest_at_ends"].items()})

    base = {name: {"r2_mean": float(np.mean(1 - (data[name][1] ** 2).mean(0) / data[name][0].current.var(0))),
                   "rmse": np.sqrt((data[name][1] ** 2).mean(0)).tolist()}
            for name in ("test_same", "test_ptp", "static")}
    report["feature_fits"] = {"model as it is": base, **feature_fits(data, load_robot("ur10e"))}
    for key, row in report["feature_fits"].items():
        print(f"{key:50s} test_same {row['test_same']['r2_mean']:.4f} test_ptp {row['test_ptp']['r2_mean']:.4f} "
              f"static RMSE {np.round(row['static']['rmse'], 3)}")
    text = json.dumps(report, indent=1)
    if args.report:
        args.report.write_text(text)
    st = report["static_poses"]
    print("static RMSE [A]", np.round(st["rmse"], 3), "within-pose", np.round(st["rmse_within_pose"], 3),
          "inside band", np.round(st["inside_band_fraction"], 2))
    for k, v in report["relaxation"].items():
        print("relaxation", k, {a: (round(b, 3) if isinstance(b, float) else b) for a, b in v.items()})


if __name__ == "__main__":
    main()
