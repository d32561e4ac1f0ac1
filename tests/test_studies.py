"""The studies' sampling and input checks (the studies themselves run for minutes; their
committed output is results/studies/)."""

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.studies import FRICTION, SPREAD, friction_samples


def test_friction_samples_are_reproducible_and_within_50_percent():
    a, b = friction_samples(200, seed=7), friction_samples(200, seed=7)
    assert a == b  # same seed, same samples (the same for both controllers)
    assert friction_samples(200, seed=8) != a
    for name, nominal in FRICTION.items():
        ratio = np.array([s[name] for s in a]) / nominal
        assert ratio.min() >= 1 - SPREAD and ratio.max() <= 1 + SPREAD
        # 200 uniform samples cover the range: the extremes lie within 5 % of its ends
        assert ratio.min() < 1 - SPREAD + 0.05 and ratio.max() > 1 + SPREAD - 0.05


@pytest.mark.parametrize("argv,words", [
    (["studies", "--samples", "0"], "--samples must be >= 1, got 0"),
    (["studies", "--only", "squircle"], "unknown trajectory 'squircle'"),
    (["studies", "--study", "weather"], "invalid choice: 'weather'"),
])
def test_bad_input(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
