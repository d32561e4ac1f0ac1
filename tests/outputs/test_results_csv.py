"""timeseries.csv through the C formatter (orchestrator/cosim/csrc/agv_csv.c) is byte for byte the
file Python's '%.10g' formatting writes (identical runs must keep giving identical files,
whichever route wrote them)."""

import math
import random
import struct

import numpy as np

from orchestrator.cosim import kernel
from orchestrator.outputs import results


def _python_text(columns, data):
    row = ",".join(["%.10g"] * len(columns)) + "\n"
    return (",".join(columns) + "\n" + (row * len(data)) % tuple(data.ravel().tolist())).encode()


def _values(n):
    rng = random.Random(21)
    vals = []
    while len(vals) < n:  # random bit patterns: every exponent, subnormals, both signs
        vals.append(struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0])
    vals += [rng.uniform(-10, 10) for _ in range(n)]
    vals += [rng.uniform(-1, 1) * 10.0 ** rng.randint(-22, 40) for _ in range(n)]
    vals += [k * 0.001 for k in range(40001)]  # the time column
    # ties at the 10th digit (exactly representable: the exact route), near-ties, carries
    vals += [float(rng.randint(10**9, 10**10)) * 10 + 5 for _ in range(2000)]
    vals += [(rng.randint(10**9, 10**10) + 0.5) * 10.0 ** rng.randint(-25, 25) for _ in range(n // 4)]
    vals += [9999999999.5, 99999999995.0, 12345678905.0, 0.5, 1e10, 1e9, 9.9999999995e-5,
             123456789.05, 0.0, -0.0, math.inf, -math.inf, math.nan, -math.nan, 5e-324,
             1e-18, 9.99999999e-19, 1e36, 9.99999999999e35, 1e-5, 1e-4, 0.1, 1 / 3]
    vals = vals[:len(vals) - len(vals) % 9]
    return np.array(vals).reshape(-1, 9)


def test_c_formatter_writes_pythons_bytes(tmp_path):
    assert kernel.load() is not None, kernel.unavailable()
    data = _values(100_000)
    columns = [f"c{j}" for j in range(data.shape[1])]
    assert results._c_formatter(len(columns)) is not None  # the C route is the one written
    results.write_csv(tmp_path / "c.csv", columns, data)
    assert (tmp_path / "c.csv").read_bytes() == _python_text(columns, data)


def test_blocks_and_the_python_route_write_the_same_file(tmp_path, monkeypatch):
    """Blocks of a long run (several CSV blocks, a short last one) through C, and the whole
    array through the Python fallback (no kernel): identical bytes."""
    rng = np.random.default_rng(5)
    data = rng.standard_normal((3 * results.CSV_BLOCK_ROWS + 17, 5)) * 10.0 ** rng.integers(-6, 6, (1, 5))
    columns = ["time", "a.x", "a.y", "b.z", "b.w"]
    blocks = [data[i:i + 1000] for i in range(0, len(data), 1000)]
    results.write_csv(tmp_path / "c.csv", columns, iter(blocks))
    monkeypatch.setattr(kernel, "load", lambda: None)
    assert results._c_formatter(len(columns)) is None
    results.write_csv(tmp_path / "py.csv", columns, data)
    assert (tmp_path / "c.csv").read_bytes() == (tmp_path / "py.csv").read_bytes() \
        == _python_text(columns, data)
