"""No dead code: vulture at 80 % confidence finds nothing in the project's Python, with the
names an interface requires listed, each with its reason, in devtools/vulture_whitelist.py."""

import pytest
import subprocess
import sys
from pathlib import Path

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

ROOT = Path(__file__).resolve().parents[2]


def test_vulture_finds_no_unused_code():
    paths = ["orchestrator", "sources", "tests", "bench_models", "devtools"]
    r = subprocess.run([sys.executable, "-m", "vulture", "--min-confidence", "80", *paths],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.stdout == "" and r.returncode == 0, r.stdout + r.stderr
