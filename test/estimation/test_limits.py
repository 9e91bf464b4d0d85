"""Every number of params/estimator.yaml has a physical range (estimation/limits.py), and the
shipped values sit inside them."""

from __future__ import annotations

from delan_ros.estimation.core import load_estimator_params
from delan_ros.estimation.limits import RANGES, range_errors

CHOICES = {"latency_samples"}  # 0 or 1: checked by EstimatorConfig as a choice, not a range


def _numeric(value) -> bool:
    values = value if isinstance(value, list) else [value]
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def test_every_numeric_parameter_has_a_range_and_the_defaults_are_in_it() -> None:
    for name in ("estimator", "estimator_sim"):
        from delan_ros.resources import params_path

        params = load_estimator_params(params_path(name))
        numeric = {k for k, v in params.items() if _numeric(v)} - CHOICES
        assert numeric - RANGES.keys() == set(), f"{name}: parameters without a range"
        assert range_errors(params) == []
