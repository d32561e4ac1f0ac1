"""Every JSON file of a result is strict JSON (RFC 8259: no ``Infinity``/``NaN``): non-finite
floats are written as the strings "inf", "-inf", "nan" (orchestrator.outputs.results.jsonable,
README "Outputs"), and ``e_max`` reads back from metrics.json as the run used it."""

import json
import math
import sys

import numpy as np
import pytest

from orchestrator import simulate
from orchestrator.outputs.results import jsonable


def strict_loads(text):
    """json.loads that refuses the non-standard constants Python's json accepts."""
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def test_strict_parser_refuses_what_python_writes_by_default():
    # the parser of these tests can fail: Python's default json.dumps writes Infinity/NaN
    for value in (math.inf, -math.inf, math.nan):
        with pytest.raises(ValueError, match="not strict JSON"):
            strict_loads(json.dumps({"x": value}))


def test_jsonable_writes_non_finite_values_as_strings():
    record = {"a": math.inf, "b": [-math.inf, np.float64("nan")], "c": (1.5, np.int64(2))}
    text = json.dumps(jsonable(record), allow_nan=False)
    assert strict_loads(text) == {"a": "inf", "b": ["-inf", "nan"], "c": [1.5, 2]}


@pytest.mark.parametrize("e_max, expected", [(0.25, 0.25), (math.inf, "inf")])
def test_metrics_json_is_strict_and_records_e_max(fmu_dir, tmp_path, e_max, expected):
    # a short native run with a non-default e_max; with e_max = inf the record holds a
    # non-finite value (e_max itself)
    run = simulate("circle", stop=0.05, e_max=e_max, parameters={"tracker.K": 1.25})
    out = run.save(tmp_path / "r", plot=False)
    record = strict_loads((out / "metrics.json").read_text())
    assert record["e_max"] == expected
    # "no limit" is the largest double (finite, a plain JSON number: docs/fmi-notes.md)
    assert record["parameters"]["plant"]["gamma_max"] == sys.float_info.max
    assert record["parameters"]["tracker"]["K"] == 1.25
    assert record["MAX"] == run.metrics["MAX"] and math.isfinite(record["MAX"])
