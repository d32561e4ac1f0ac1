"""The docs site (mkdocs.yml, docs/) builds with warnings as errors: every page is in the
navigation, every link and anchor resolves, and the API reference is generated from the
numpydoc docstrings without a warning. Its tools come with the ``docs`` extra, which the
``test`` extra includes, so this runs wherever the suite runs."""

import pytest
import os
import subprocess
import sys
from pathlib import Path

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

ROOT = Path(__file__).resolve().parents[2]


def test_docs_site_builds_strictly(tmp_path):
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    # not --quiet: it hides the warnings --strict counts
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "--config-file", str(ROOT / "mkdocs.yml"), "--site-dir", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    reference = (tmp_path / "site" / "reference" / "index.html").read_text()
    # the reference is generated: simulate's numpydoc sections are rendered, not left as text
    assert "orchestrator.api.simulate" in reference and "<table" in reference
    for page in ("index.html", "getting-started/index.html", "model/index.html",
                 "interop/index.html", "fmi-notes/index.html", "extending/index.html",
                 "performance/index.html", "mutation/index.html"):
        assert (tmp_path / "site" / page).is_file(), page
