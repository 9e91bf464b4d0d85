"""The diagnose report: JSON of CONTRACT section 5 (plus extra fields) and a markdown summary."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from delan_ros.data.outputs import write_text_atomic
from delan_ros.diagnose.residuals import residual_summary
from delan_ros.diagnose.results import Diagnosis
from delan_ros.metrics import nmse


def _num(x: Any, digits: int = 6) -> Any:
    """Plain JSON numbers (lists for arrays), rounded to ``digits`` significant digits."""
    if isinstance(x, Mapping):
        return {str(k): _num(v, digits) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return [_num(v, digits) for v in x.tolist()]
    if isinstance(x, (list, tuple)):
        return [_num(v, digits) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        value = float(x)
        return float(f"{value:.{digits}g}") if np.isfinite(value) else None
    return x


def metrics(pred: np.ndarray, meas: np.ndarray) -> dict[str, Any]:
    """Held-out NMSE and R^2 per joint (R^2 = 1 - SSE / SST) and their means."""
    e = nmse(meas, pred)
    r2 = 1.0 - e
    return {"nmse": e.tolist(), "r2": r2.tolist(), "nmse_mean": float(np.mean(e)),
            "r2_mean": float(np.mean(r2))}


def compare_learned(dg: Diagnosis, model: Any) -> None:
    """Add a learned model's held-out NMSE / R^2 and the physics-vs-network split to ``dg``.

    The gap is measured from the nominal model (without any ``--extends`` overlay): how much of
    the mean NMSE the learned model removes, how much of that the extended physics model (overlay
    + findings) removes, and what the network still adds beyond it.
    """
    d, test = dg.data, dg.split.test
    pred = model.predict(d.q, d.qd, d.qdd, d.wrench).current
    meas = d.current[test]
    nominal = dg.pred_nominal if dg.pred_nominal is not None else dg.pred_simulation
    nom, ext, net = (nmse(meas, p[test]) for p in (nominal, dg.pred_extended, pred))
    gap = float(np.mean(nom) - np.mean(net))
    physics = float(np.mean(nom) - np.mean(ext))
    dg.pred_learned = pred
    dg.learned = {
        **metrics(pred[test], meas),
        "gap_nmse": gap,  # mean NMSE the learned model removes from the nominal model's
        "physics_nmse": physics,  # ... and the part the extended physics model removes
        "physics_share": float(physics / gap) if gap > 0 else None,
        "network_adds_nmse": float(np.mean(ext) - np.mean(net)),
    }


def report_dict(dg: Diagnosis, *, tau_rb: np.ndarray | None = None,
                wrench_torque: np.ndarray | None = None,
                model_path: str | None = None) -> dict[str, Any]:
    """The report JSON (CONTRACT section 5 fields first, extra fields after)."""
    d, test = dg.data, dg.split.test
    meas = d.current[test]
    sim, ext = metrics(dg.pred_simulation[test], meas), metrics(dg.pred_extended[test], meas)
    var = np.maximum(np.var(meas, axis=0), 1e-12)
    findings = []
    for f in dg.findings:
        findings.append({
            "effect": f.effect, "joints": [int(j) for j in f.joints],
            "parameters": _num(f.parameters), "nmse_before": _num(f.nmse_before),
            "nmse_after": _num(f.nmse_after), "confidence": _num(f.confidence, 3),
            "heldout_gain": _num(f.gain, 4), "t_stat": _num(min(f.t_stat, 1e6), 4),
            "alternatives": _num(f.alternatives, 4),
        })
    out: dict[str, Any] = {
        "robot": dg.robot,
        "samples": len(d),
        "simulation": _num(sim),
        "findings": findings,
        "extended": _num(ext),
        "data_problems": _num(dg.data_problems, 4),
        "notes": list(dg.notes),
        "nominal": _num(metrics(dg.pred_nominal[test], meas)) if dg.pred_nominal is not None
        else _num(sim),
        "heldout": {"samples": int(test.sum()), "blocks": int(dg.split.test_blocks().size),
                    "method": "contiguous blocks of each trajectory, every 3rd block held out"},
        "noise_floor_nmse": _num(dg.noise_var / var),
        "sources": list(d.sources),
        "base_effects": _num(dg.base.to_dict()) if dg.base else {},
        "extended_effects": _num(dg.effects.to_dict()),
    }
    if tau_rb is not None:
        out["residuals"] = {
            "simulation": residual_summary(d, dg.pred_simulation, tau_rb, wrench_torque),
            "extended": residual_summary(d, dg.pred_extended, tau_rb, wrench_torque)}
    if dg.learned is not None:
        out["learned_model"] = {"path": model_path, **_num(dg.learned)}
    return out


def write_report(path: str | Path, report: Mapping[str, Any]) -> Path:
    """Write the report JSON (atomically)."""
    return write_text_atomic(path, json.dumps(report, indent=2) + "\n")


def _fmt(values: Any, digits: int = 3) -> str:
    return " ".join(f"{v:.{digits}f}" for v in values)


def _params_text(params: Mapping[str, Any], joints: list[int], dof: int) -> str:
    parts = []
    for key, value in params.items():
        arr = np.asarray(value, dtype=float).reshape(-1)
        if arr.size == dof:  # per joint: the values on ``joints``
            parts.append(f"{key}=[" + ", ".join(f"{arr[j]:.4g}" for j in joints) + "]")
        elif arr.size == 3:
            parts.append(f"{key}=[" + ", ".join(f"{v:.3g}" for v in arr) + "]")
        else:
            parts.append(f"{key}={arr[0]:.4g}")
    return ", ".join(parts) if parts else "-"


def markdown_summary(report: Mapping[str, Any]) -> str:
    """Human-readable summary of a report dict."""
    sim, ext = report["simulation"], report["extended"]
    dof = len(sim["nmse"])  # the robot's joints
    lines = [f"# delan diagnose: {report['robot']}, {report['samples']} samples "
             f"({report['heldout']['samples']} held out in {report['heldout']['blocks']} blocks)", ""]
    if report.get("base_effects"):
        lines += [f"Diagnosed against nominal + overlay ({', '.join(report['base_effects'])}).", ""]
    problems = report.get("data_problems") or []
    if problems:
        lines += ["## The data look wrong", "",
                  "These best fits are physically implausible, so they are not reported as effects:", ""]
        for p in problems:
            lines.append(f"- `{p['effect']}` {p['joints']}: {'; '.join(p['problems'])}")
        lines += ["", "Likely causes: " + "; ".join(problems[0].get("likely_causes", [])), ""]
    if not report["findings"] and not problems:
        lines += ["**No significant effect**: the model explains the data down to the noise.", ""]
    elif not report["findings"]:
        lines += ["**No plausible effect found.**", ""]
    else:
        lines += ["## What the simulation gets wrong (most important first)", "",
                  "| # | effect | joints | parameters (on those joints) | held-out gain | confidence |",
                  "|---|---|---|---|---|---|"]
        for k, f in enumerate(report["findings"], 1):
            lines.append(f"| {k} | `{f['effect']}` | {f['joints']} | "
                         f"{_params_text(f['parameters'], f['joints'], dof)} | "
                         f"{100 * f['heldout_gain']:.1f} % | {f['confidence']:.2f} |")
        lines.append("")
    for note in report.get("notes") or []:
        lines += [f"Note: {note}", ""]
    lines += ["## Held-out fit per joint", "", "| | " + " | ".join(f"J{j}" for j in range(dof))
              + " | mean |", "|---" * (dof + 2) + "|",
              "| NMSE simulation | " + " | ".join(f"{v:.4f}" for v in sim["nmse"])
              + f" | {sim['nmse_mean']:.4f} |",
              "| NMSE extended | " + " | ".join(f"{v:.4f}" for v in ext["nmse"])
              + f" | {ext['nmse_mean']:.4f} |",
              "| R2 simulation" + (" (nominal + overlay)" if report.get("base_effects") else "")
              + " | " + " | ".join(f"{v:.3f}" for v in sim["r2"])
              + f" | {sim['r2_mean']:.3f} |",
              "| R2 extended | " + " | ".join(f"{v:.3f}" for v in ext["r2"])
              + f" | {ext['r2_mean']:.3f} |",
              *(["| R2 nominal (no overlay) | " + " | ".join(f"{v:.3f}" for v in report["nominal"]["r2"])
                 + f" | {report['nominal']['r2_mean']:.3f} |"] if report.get("base_effects") else []),
              "| noise floor NMSE | " + " | ".join(f"{v:.4f}" for v in report["noise_floor_nmse"])
              + " | |"]
    learned = report.get("learned_model")
    if learned:
        lines += ["| R2 learned model | " + " | ".join(f"{v:.3f}" for v in learned["r2"])
                  + f" | {learned['r2_mean']:.3f} |", "",
                  f"Learned model `{learned.get('path')}`: it removes {learned['gap_nmse']:.4f} of the "
                  f"nominal model's mean NMSE; the extended physics model removes "
                  f"{learned['physics_nmse']:.4f}"
                  + (f" ({100 * learned['physics_share']:.0f} % of the gap)"
                     if learned.get("physics_share") is not None else "")
                  + f"; the network still adds {learned['network_adds_nmse']:.4f}."]
    lines.append("")
    return "\n".join(lines)
