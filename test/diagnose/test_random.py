"""A CI-sized sample of the randomized suite (independent generator, see randomsuite.py): random
effects at random sizes on random joints, UR5 / UR10e, Fourier / point-to-point, 100 / 125 / 500 Hz,
white / coloured noise, quantised positions. The >= 100-case run is bench/bench_diagnose_random.py."""

from __future__ import annotations

import pytest



#: (seed, hidden effects, robot): a clean run, singles, pairs, a UR5e, triples on coloured and white
#: noise (seeds outside the benchmark's).
SAMPLE = [(31001, 0, None), (31025, 1, None), (31013, 1, None), (31012, 2, None), (31034, 2, None),
          (31040, 2, "ur5e"), (31050, 3, None), (31054, 3, None)]


@pytest.mark.parametrize("seed,size,robot", SAMPLE)
def test_random_case_is_diagnosed_right(seed, size, robot, diagnosed_case):
    case, result, row = diagnosed_case
    assert row["right"], (case.label, case.params, case.joints,
                          [(f.effect, f.joints, f.parameters) for f in result.findings], row)
    # a confident finding is a right one (calibration on the benchmark: docs/diagnose.md)
    assert all(f.confidence > 0.5 for f in result.findings), [(f.effect, f.confidence)
                                                               for f in result.findings]
