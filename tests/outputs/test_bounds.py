"""The bounds of orchestrator/bounds.py (issue 30, items 12 and 17): a run whose recorded
output would not fit the cap or the free space, and an animation of too many frames, are
refused by an estimate before anything is allocated or written. The CLI rows are in
tests/commands/test_cli.py (BAD); these are the free-space cases, which need a small disk."""

import pytest

from orchestrator import bounds
from orchestrator.errors import ConfigError

GB = bounds.GB


def test_the_estimate_is_checked_against_the_cap_and_the_free_space(tmp_path, monkeypatch):
    columns = 41  # the lemniscate's recorded columns
    # 40 s at 1 ms: about 21 MB of CSV; fits
    assert bounds.check_recording(40.0, 1e-3, columns, tmp_path / "out") == pytest.approx(
        40_000 * columns * bounds.CSV_BYTES_PER_VALUE)
    free = {}
    monkeypatch.setattr(bounds, "_free", lambda path: (free.get("out", 1e15), tmp_path)
                        if "out" in str(path) else (free.get("tmp", 1e15), tmp_path / "tmp"))
    monkeypatch.setattr(bounds, "_device", lambda path: str(path))  # two file systems
    free["out"] = 1 * GB  # 1e4 s: 5.33 GB of CSV beside --out
    with pytest.raises(ConfigError, match=r"about 5.33 GB of timeseries.csv, but .* has 1 GB "
                                          "free; shorten --stop or write --out elsewhere"):
        bounds.check_recording(1e4, 1e-3, columns, tmp_path / "out")
    free["out"], free["tmp"] = 100 * GB, 1 * GB  # the spill file: 3.28 GB in TMPDIR
    with pytest.raises(ConfigError, match=r"about 3.28 GB in its spill file in .*tmp, but .* "
                                          "has 1 GB free"):
        bounds.check_recording(1e4, 1e-3, columns, tmp_path / "out")
    free["tmp"] = 100 * GB
    assert bounds.check_recording(1e4, 1e-3, columns, tmp_path / "out") > 5 * GB
    with pytest.raises(ConfigError, match="more than the cap of 1 GB; shorten --stop, lengthen "
                                          "--step or raise the cap with --max-output GB"):
        bounds.check_recording(1e4, 1e-3, columns, tmp_path / "out", cap=1 * GB)
    with pytest.raises(ConfigError, match="inf rows"):
        bounds.check_recording(float("inf"), 1e-3, columns, tmp_path / "out")


@pytest.mark.parametrize("n", [20_001, 1e300, float("inf"), float("nan")])
def test_counts_beyond_a_bound_are_refused_as_floats(n):
    with pytest.raises(ConfigError, match="more than the 20000 allowed"):
        bounds.check_count(n, bounds.MAX_FRAMES, "frames", "hint")
    assert bounds.check_count(20_000.0, bounds.MAX_FRAMES, "frames", "hint") == 20_000
