"""The studies' sampling and input checks (the studies themselves run for minutes; their
committed output is results/studies/)."""

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.reports.studies import FRICTION, SPREAD, friction_samples, nominal_friction


def test_friction_samples_are_reproducible_and_within_50_percent(fmu_dir):
    from orchestrator.cosim.figure2 import figure2_system
    nominal = nominal_friction(figure2_system("circle", fmu_dir=fmu_dir))
    # Table 1, read from the plant FMU's start values (not copied into the orchestrator)
    assert nominal == {"F_sw": 2.94e-2, "F_vw": 5e-4, "C_roll": 0.01, "F_sh": 0.1, "F_vh": 0.01}
    a, b = friction_samples(nominal, 200, seed=7), friction_samples(nominal, 200, seed=7)
    assert a == b  # same seed, same samples (the same for both controllers)
    assert friction_samples(nominal, 200, seed=8) != a
    assert set(a[0]) == set(FRICTION)
    for name, nominal in nominal.items():
        ratio = np.array([s[name] for s in a]) / nominal
        assert ratio.min() >= 1 - SPREAD and ratio.max() <= 1 + SPREAD
        # 200 uniform samples cover the range: the extremes lie within 5 % of its ends
        assert ratio.min() < 1 - SPREAD + 0.05 and ratio.max() > 1 + SPREAD - 0.05


@pytest.mark.parametrize("argv,words", [
    (["studies", "--samples", "0"], "samples must be an integer >= 1, got 0"),
    (["studies", "--only", "squircle"], "unknown trajectory 'squircle'"),
    (["studies", "--study", "weather"], "invalid choice: 'weather'"),
])
def test_bad_input(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_a_small_studies_run_reports_the_tracking_after_the_start_up(fmu_dir, tmp_path):
    """Both studies on the circle with 2 friction samples on the native twins (the same runs
    bit for bit, seconds instead of minutes): every row carries the metrics over t > 5 s
    beside the whole run's, and STUDIES.md prints them with a verdict for each."""
    import pandas as pd
    out = tmp_path / "st"
    assert main(["studies", "--only", "circle", "--samples", "2", "--workers", "0",
                 "--fmus", "native", "--out", str(out), "--no-progress"]) == 0
    md = (out / "STUDIES.md").read_text()
    coupling = pd.read_csv(out / "coupling.csv")
    done = coupling[coupling["reason"] == "finished"]
    # after the start-up the error is the tracking's: smaller than the whole run's
    assert len(done) >= 4 and (done["late_MAE_cm"] < done["MAE_cm"]).all()
    assert "MAE t > 5 s [cm]" in md
    mc = pd.read_csv(out / "friction_mc.csv")
    assert len(mc) == 4 and (mc["guidance-late_MAE_cm"] < mc["guidance_MAE_cm"]).all()
    for e in ("guidance", "guidance-late", "tracking", "tracking-late"):
        assert f"- circle, {e} error: " in md
        assert f"| circle | lpc | {e} | 2/2 |" in md
