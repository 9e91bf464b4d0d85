"""What a held joint's residual follows on the real UR10e's joint-wise runs.

In each jointwise_motion run one joint moves and the other five are held still by their
controllers. For every held joint (|qd_j| < 0.01 rad/s) while the moving one turns faster than
0.05 rad/s, the observer residual of the bundled model (estimator core, params/estimator.yaml) is
regressed on functions of the moving joint alone: its position (two harmonics), its velocity
(linear and a smoothed sign), its acceleration, and position and velocity together. The share of
the residual's variance each explains (R²) says what kind of error it is: a function of the pose
(gravity-like, or something pulling on the arm), of the velocity (friction-like), or neither.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_held_joints.py --shared ../shared [--model FILE]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from delan_ros.data.importers import import_csv
from delan_ros.estimation.core import EstimatorConfig, load_estimator_params, make_model
from delan_ros.metrics import r2
from delan_ros.resources import params_path, resource_dir

from bench_contact_real import fresh_core

HELD_SPEED = 0.01  # [rad/s]
MOVING_SPEED = 0.05  # [rad/s]


def explained(r: np.ndarray, columns: list[np.ndarray]) -> float:
    """R² (delan_ros.metrics) of the least-squares fit of ``r`` on a constant and ``columns``."""
    A = np.stack([np.ones_like(r), *columns], axis=1)
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    return float(r2(r[:, None], (A @ coef)[:, None])[0])


def bases(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> dict[str, list[np.ndarray]]:
    pos = [np.sin(q), np.cos(q), np.sin(2 * q), np.cos(2 * q)]
    vel = [qd, np.tanh(qd / 0.02)]
    return {"position": pos, "velocity": vel, "acceleration": [qdd], "position + velocity": pos + vel}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--model", default=str(resource_dir("trained_models") / "ur10e_delan_motor.pt"))
    args = parser.parse_args()
    model = make_model(args.model, "ur10e")
    config = EstimatorConfig.from_params(load_estimator_params(str(params_path("estimator"))))
    runs = sorted((args.shared / "data" / "ur10e_real" / "jointwise_motion").glob("*.csv"))
    print("| moving joint | held joint | residual std [N m] | R² position | velocity | acceleration "
          "| position + velocity |")
    print("|---|---|---|---|---|---|---|")
    for path in runs:
        rec, _ = import_csv(path, "ur10e")
        out = fresh_core(model, config).process_batch(rec.stamps, rec.q, rec.qd, rec.current)
        m = int(np.argmax(np.abs(rec.qd).sum(axis=0)))  # the joint this run moves (the most travel)
        for j in range(rec.q.shape[1]):
            held = (np.abs(rec.qd[:, j]) < HELD_SPEED) & (np.abs(rec.qd[:, m]) > MOVING_SPEED)
            if j == m or held.sum() < 500:
                continue
            r = out.residual[held, j]
            shares = [explained(r, cols) for cols in
                      bases(rec.q[held, m], rec.qd[held, m], out.qdd[held, m]).values()]
            print(f"| {m + 1} | {j + 1} | {r.std():.2f} | " + " | ".join(f"{s:.2f}" for s in shares) + " |")


if __name__ == "__main__":
    main()
