"""Provenance at load and libraries checked before load (issue 20, findings 4, 5, 13): the
SHA-256 and GUID a result records are those of the bytes that were loaded; a file swapped
between its check and its load is refused; the stepping kernel's library is checked as the
FMUs' are and rebuilt when damaged; repeated runs of one .ssp load its FMUs once."""

import gc
import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile

import pytest

from orchestrator import files, simulate
from orchestrator.cosim import fmi
from orchestrator.errors import FmuFileError
from orchestrator.paths import ROOT

PI = "PiSpeedControllerC.fmu"


def sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def with_comment(src, dst, comment):
    """``src`` with a zip comment: other bytes (another SHA-256), the same FMU inside."""
    shutil.copy(src, dst)
    with zipfile.ZipFile(dst, "a") as z:
        z.comment = comment
    return dst


def test_the_recorded_sha256_is_that_of_the_bytes_that_ran(fmu_dir, tmp_path):
    """Finding 4: the replacement file is swapped after the run and before the save; the
    result records the SHA-256 of the file that ran, not of the one found at save time."""
    pi = with_comment(fmu_dir / PI, tmp_path / "pi.fmu", b"the one that runs")
    ran = sha(pi)
    run = simulate("circle", fmus="native", stop=0.2, replace={"pi_left": str(pi)})
    with_comment(fmu_dir / PI, tmp_path / "other.fmu", b"swapped in afterwards")
    os.replace(tmp_path / "other.fmu", pi)
    assert sha(pi) != ran
    out = run.save(tmp_path / "res", plot=False)
    rec = json.loads((out / "metrics.json").read_text())["fmus"]
    assert rec["pi_left"]["sha256"] == ran
    assert rec["pi_right"]["sha256"] == sha(fmu_dir / PI)  # the untouched one as it is
    assert run.provenance["fmus"]["pi_left"]["sha256"] == ran


def test_a_file_swapped_between_its_check_and_its_load_is_refused(fmu_dir, tmp_path):
    """The class: the model description and the code that are loaded must be those that
    were checked; another FMU (another GUID) put in place after the check is refused."""
    path = tmp_path / "pi.fmu"
    with_comment(fmu_dir / PI, path, b"checked")
    checked = fmi.FmuFile(path)
    shutil.copy(fmu_dir / "InverseKinematicsC.fmu", path)  # another model, another GUID
    with pytest.raises(FmuFileError, match="changed after it was checked"):
        fmi.extraction_for(checked)


def test_the_same_bytes_at_another_path_are_loaded_once(fmu_dir, tmp_path):
    """Extractions are keyed by content: a copy is neither unzipped nor loaded again, and
    the recorded SHA-256 is the copy's (the same bytes)."""
    a = with_comment(fmu_dir / PI, tmp_path / "a.fmu", b"same")
    b = tmp_path / "b.fmu"
    shutil.copy(a, b)
    ea, eb = fmi.extraction_for(fmi.FmuFile(a)), fmi.extraction_for(fmi.FmuFile(b))
    assert ea is eb and ea.sha256 == sha(a) == sha(b)


@pytest.fixture(scope="module")
def ssp(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp") / "circle"
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "export-ssp", "circle",
                           "--fmus", "native", "--out", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return next(out.glob("*.ssp"))


def _size(d):
    return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(d) for f in fs)


@pytest.mark.subprocess
def test_repeated_runs_of_one_ssp_load_its_fmus_once(ssp):
    """Finding 13: each simulate(system=<.ssp>) unzips the archive again, but its FMUs (the
    same bytes) are loaded once, and the archive's copy is removed when the run is dropped:
    after the first call, neither the loaded libraries nor the temporary files grow."""
    simulate(system=str(ssp), stop=0.2)
    gc.collect()
    loaded, size = len(fmi._EXTRACTIONS), _size(files._process_dir())
    for _ in range(3):
        run = simulate(system=str(ssp), stop=0.2)
        assert run.completed
        del run
        gc.collect()
    assert len(fmi._EXTRACTIONS) == loaded
    assert _size(files._process_dir()) == size


KERNEL = """
import sys
from pathlib import Path
from orchestrator.cosim import kernel
kernel.KERNEL_DIR = Path(sys.argv[1])
so = kernel.compile_kernel()
whole = so.read_bytes()
damage = sys.argv[2]
so.write_bytes(whole[:len(whole) // 2] if damage == "truncated" else b"\\0" * len(whole))
from orchestrator import simulate
run = simulate("circle", fmus="native", stop=0.2, loop=sys.argv[3])
run.save(Path(sys.argv[1]) / "out", plot=False)  # the CSV writer loads the kernel too
print(run.result.loop, kernel.unavailable(), so.read_bytes() == whole, flush=True)
"""


@pytest.mark.subprocess
@pytest.mark.parametrize("damage", ["truncated", "zeros"])
@pytest.mark.parametrize("loop", ["auto", "python"])
def test_a_damaged_kernel_library_is_rebuilt_not_loaded(fmu_dir, tmp_path, damage, loop):
    """Finding 5: a truncated kernel library ended the process with SIGBUS (with the Python
    loop too: the CSV writer loads it after the run, so the results were lost). Now it is
    checked before loading, rebuilt, and the run and its results complete."""
    proc = subprocess.run([sys.executable, "-c", KERNEL, str(tmp_path), damage, loop], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    used, why, rebuilt = proc.stdout.split()
    assert used == ("c" if loop == "auto" else "python") and why == "None" and rebuilt == "True"
    assert (tmp_path / "out" / "timeseries.csv").is_file()
