"""The FMI 3.0 versions of the native twins (issue #32): ``fmus/fmi3/<Name>C.fmu``.

A native FMI 3.0 twin is built from the FMI 2.0 twin in ``fmus/`` (built first) and nothing
written for it alone: the same model file ``sources/c/<Name>C.c`` and runtime, with the FMI 2.0
functions renamed and hidden (``sources/c/agv_fmu2_hidden.c``) under the FMI 3.0 entry points
of ``sources/c/agv_fmi3.c``; ``fmu_vars.h`` is the FMI 2.0 twin's, generated again
(:func:`orchestrator.building.model_description.c_header`) with the FMI 3.0 instantiation
token in place of the GUID; the model description is the FMI 2.0 twin's translated
(:func:`orchestrator.building.fmi3.translate`), and the documentation page is its page,
retitled. Binaries: ``binaries/x86_64-linux/`` only (no win64 cross build for FMI 3.0 yet);
without a C compiler there are none, as for FMI 2.0.
"""

import hashlib
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from orchestrator.building import build_c, documentation, fmi3, model_description
from orchestrator.cosim.fmu_store import install, intact, manifest
from orchestrator.errors import BuildError
from orchestrator.paths import FMU_DIR
from orchestrator.toolchain import compiler, compiler_version

# compiled with the model file, in this order (the FMI 2.0 twin compiles agv_fmu.c instead of
# the first); shipped in the FMU's sources/ with the headers
RUNTIME = ("agv_fmu2_hidden.c", "agv_pymath.c", "agv_fmi3.c")
SHIPPED = RUNTIME + ("agv_fmu.c",) + build_c.RUNTIME_HEADERS
_TOKEN_NAMESPACE = uuid.UUID("2f7c9e0a-5d41-5b8e-8a3c-3e1f6a9b7c32")  # FMI 3.0 twins' tokens


def available(fmi2_dir=FMU_DIR):
    """The native FMI 3.0 twins this build can make: those whose FMI 2.0 twin is in
    ``fmi2_dir`` as the build wrote it."""
    return [n for n in build_c.available() if intact(n, fmi2_dir)]


def source_hash(fmu_name, cc, fmi2_dir=FMU_DIR):
    """The FMI 2.0 twin's recorded hash, this build's files, the flags and the compiler."""
    h = hashlib.sha256((manifest(fmi2_dir).get(fmu_name) or "none").encode())
    for p in [Path(__file__), Path(fmi3.__file__)] + [build_c.C_SOURCES / f for f in SHIPPED]:
        h.update(p.read_bytes())
    h.update((build_c.fmi_headers() / "fmi3Functions.h").read_bytes())
    h.update(" ".join(build_c.CFLAGS).encode())
    h.update(compiler_version(cc).encode())
    return h.hexdigest()


def build_one(fmu_name, out_dir, cc, fmi2_dir=FMU_DIR):
    """Build the native FMI 3.0 twin ``fmu_name`` (``<Name>C.fmu``) into ``out_dir`` from the
    FMI 2.0 twin in ``fmi2_dir``; return its path."""
    model_id = Path(fmu_name).stem
    with zipfile.ZipFile(Path(fmi2_dir) / fmu_name) as z:
        xml2, page = z.read("modelDescription.xml"), z.read(documentation.PAGE).decode("utf-8")
    root = ET.fromstring(xml2)
    token = str(uuid.uuid5(_TOKEN_NAMESPACE, root.get("guid")))
    root.set("guid", token)  # the binary checks the token as the FMI 2.0 runtime its GUID
    gen = Path(out_dir) / f"{model_id}-generated3"
    gen.mkdir(parents=True, exist_ok=True)
    header = model_description.c_header(ET.tostring(root), build_c.PYTHON_TWINS[fmu_name])
    (gen / "fmu_vars.h").write_text(header)
    categories = ET.fromstring(
        '<LogCategories><Category name="logStatusError" description="Log messages with '
        'fmi3Error status."/></LogCategories>')
    xml3 = fmi3.translate(xml2, token=token, tool="agv-cosim native3 (native C, no Python)",
                          categories=categories)
    so = gen / f"{model_id}.so"
    paths = [str(build_c.model_source(fmu_name))] + [str(build_c.C_SOURCES / s) for s in RUNTIME]
    build_c._compile([cc, *build_c.CFLAGS, f"-I{gen}", f"-I{build_c.C_SOURCES}",
                      f"-I{build_c.fmi_headers()}", *paths, "-o", str(so), "-lm"],
                     fmu_name, "FMI 3.0 x86_64-linux")
    fmu = Path(out_dir) / fmu_name
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml3)
        z.write(so, f"binaries/{fmi3.PLATFORM}/{model_id}.so")
        for s in (build_c.model_source(fmu_name).name,) + SHIPPED:
            z.write(build_c.C_SOURCES / s, f"sources/{s}")
        z.write(gen / "fmu_vars.h", "sources/fmu_vars.h")
        z.writestr(documentation.PAGE, fmi3.retitled(page, xml3))
    return fmu


def _compiler_or_none():
    try:
        return compiler()
    except BuildError:
        return None


def stale(fmu_dir=fmi3.FMI3_DIR, fmi2_dir=FMU_DIR):
    """The native FMI 3.0 twins missing, older than their FMI 2.0 twin or sources, or not the
    files this build wrote ([] without a compiler)."""
    cc = _compiler_or_none()
    if cc is None:
        return []
    recorded = manifest(fmu_dir)
    return [n for n in available(fmi2_dir)
            if recorded.get(n) != source_hash(n, cc, fmi2_dir) or not intact(n, fmu_dir, recorded)]


def build(names=None, fmu_dir=fmi3.FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build the native FMI 3.0 twins ``names`` (default: all available) into ``fmu_dir``;
    return the list built."""
    cc = _compiler_or_none()
    names = [n for n in (available(fmi2_dir) if names is None else names) if n in available(fmi2_dir)]
    if cc is None or not names:
        return []
    from orchestrator.cosim import fmu_store
    from orchestrator.files import private_temporary
    fmu_dir = fmu_store.claim(fmu_dir, names)
    with private_temporary("build-native3") as tmp:
        built = {}
        for name in names:
            build_one(name, tmp, cc, fmi2_dir)
            built[name] = source_hash(name, cc, fmi2_dir)
            if log:
                log(f"built fmi3/{name} (native C, {fmi3.PLATFORM})")
        install(built, tmp, fmu_dir)
    return list(built)


def ensure_built(fmu_dir=fmi3.FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build whichever native FMI 3.0 twin is missing or stale; return the list built."""
    todo = stale(fmu_dir, fmi2_dir)
    return build(todo, fmu_dir, fmi2_dir, log) if todo else []
