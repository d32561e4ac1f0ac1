"""Build the C FMUs from ``sources/c/`` into ``fmus/`` with the system C compiler.

Each C FMU is one model description (``sources/c/<Name>.xml``) and its C
sources, compiled against the FMI 2.0 headers that fmpy ships
(``fmpy/c-code``) into ``binaries/linux64/<Name>.so``. The GUID is read from
the model description and passed to the compiler, so the two cannot disagree.
The zip is written in a temporary directory and moved into ``fmus/`` under the
same lock and manifest as the Python FMUs (see :mod:`orchestrator.build`).
"""

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .errors import BuildError
from .paths import FMU_DIR, ROOT

C_SOURCES = ROOT / "sources" / "c"
# FMU file name -> (model description, C sources), all in sources/c/
C_FMUS = {
    "PiSpeedControllerC.fmu": ("PiSpeedControllerC.xml", ("PiSpeedControllerC.c",)),
}
# -ffp-contract=off: no fused multiply-add, so the C arithmetic rounds exactly
# like the Python FMU's (same IEEE double operations in the same order).
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fvisibility=default",
          "-Wall", "-Wextra")


def compiler():
    """The C compiler: $CC or gcc or cc on PATH, else BuildError."""
    for name in filter(None, (os.environ.get("CC"), "gcc", "cc")):
        path = shutil.which(name)
        if path:
            return path
    raise BuildError("no C compiler found (install gcc, e.g. apt-get install gcc, or set CC)")


def fmi_headers():
    """The directory holding fmi2Functions.h from the installed fmpy."""
    import fmpy
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise BuildError(f"fmpy's FMI 2.0 headers not found in {d}")
    return d


@functools.lru_cache(maxsize=None)  # asked by the C FMU build check and by the kernel loader
def _compiler_version(cc):
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (out.splitlines() or ["unknown"])[0]


def source_hash(fmu_name, cc=None):
    """Hash of the model description, the C sources, the headers and the compiler."""
    xml, sources = C_FMUS[fmu_name]
    h = hashlib.sha256()
    for p in [C_SOURCES / xml] + [C_SOURCES / s for s in sources] + [fmi_headers() / "fmi2Functions.h"]:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update(" ".join(CFLAGS).encode())
    h.update(_compiler_version(cc or compiler()).encode())
    return h.hexdigest()


def _model_info(xml_path):
    root = ET.parse(xml_path).getroot()
    cs = root.find("CoSimulation")
    if cs is None or not root.get("guid"):
        raise BuildError(f"{xml_path.name}: needs a guid and a CoSimulation element")
    return root.get("guid"), cs.get("modelIdentifier")


def first_error(proc):
    """The compiler's first line that mentions an error (else its last line)."""
    lines = (proc.stderr or proc.stdout).strip().splitlines() or ["no output"]
    return next((ln for ln in lines if "error" in ln), lines[-1])


def build_one(fmu_name, out_dir, cc):
    """Compile ``fmu_name`` into ``out_dir``; return the FMU path."""
    xml, sources = C_FMUS[fmu_name]
    guid, model_id = _model_info(C_SOURCES / xml)
    if f"{model_id}.fmu" != fmu_name:
        raise BuildError(f"{xml}: modelIdentifier {model_id!r} does not match {fmu_name}")
    so = Path(out_dir) / f"{model_id}.so"
    cmd = [cc, *CFLAGS, f'-DMODEL_GUID="{guid}"', f"-I{fmi_headers()}",
           *[str(C_SOURCES / s) for s in sources], "-o", str(so), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or not so.is_file():
        raise BuildError(f"compiling {fmu_name} failed: {first_error(proc)}")
    fmu = Path(out_dir) / fmu_name
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(C_SOURCES / xml, "modelDescription.xml")
        z.write(so, f"binaries/linux64/{model_id}.so")
        for s in sources:
            z.write(C_SOURCES / s, f"sources/{s}")
    return fmu


def _compiler_or_none(log):
    """The compiler, or None (logged): the C FMUs are optional, a run without them works."""
    try:
        return compiler()
    except BuildError as exc:
        if log:
            log(f"skipped the C FMUs ({', '.join(C_FMUS)}): {exc}")
        return None


def stale(fmu_dir=FMU_DIR, log=None):
    """Names of the C FMUs that are missing or older than their sources ([] without a compiler)."""
    from .build import _manifest
    manifest = _manifest(fmu_dir)
    cc = _compiler_or_none(log)
    if cc is None:
        return []
    return [n for n in C_FMUS
            if not (Path(fmu_dir) / n).is_file() or manifest.get(n) != source_hash(n, cc)]


def build(names=None, fmu_dir=FMU_DIR, log=None):
    """Build ``names`` (default: all C FMUs) into ``fmu_dir``; return the list built."""
    from .build import install
    names = list(C_FMUS) if names is None else [n for n in names if n in C_FMUS]
    if not names:
        return []
    cc = _compiler_or_none(log)
    if cc is None:
        return []
    fmu_dir = Path(fmu_dir)
    fmu_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"agv-buildc-{os.getpid()}-") as tmp:
        built = {}
        for name in names:
            build_one(name, tmp, cc)
            built[name] = source_hash(name, cc)
            if log:
                log(f"built {name} (C, {os.path.basename(cc)})")
        install(built, tmp, fmu_dir)
    return list(built)


def ensure_built(fmu_dir=FMU_DIR, log=None):
    """Build whichever C FMU is missing or stale; return the list built."""
    todo = stale(fmu_dir, log)
    return build(todo, fmu_dir, log) if todo else []
