"""win64 binaries of the native FMUs: cross-compiled with MinGW-w64, each DLL exports every
FMI 2.0 co-simulation function (read from its PE export table) and imports only system
DLLs; under Wine, the whole native system runs from a plan folder in the C host compiled
for win64 and agrees with the Linux run within a stated bound."""

import os
import re
import shutil
import struct
import subprocess
import zipfile

import numpy as np
import pytest
from test_system_host import HOST, native_system, read_csv, run_host

from orchestrator.building import build_c
from orchestrator.plan import write_plan

NATIVE = sorted(build_c.available())
OBJDUMP = "x86_64-w64-mingw32-objdump"


def fmi2_functions():
    """The FMI 2.0 functions every co-simulation FMU exports, from the standard header."""
    text = (build_c.fmi_headers() / "fmi2Functions.h").read_text()
    # the declarations: common functions, then a Model Exchange section, then Co-Simulation
    decl = text[text.index("FMI2_Export fmi2"):]
    common, rest = decl.split("Functions for FMI2 for Model Exchange", 1)
    _, cosim = rest.split("Functions for FMI2 for Co-Simulation", 1)
    names = re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", common + cosim)
    assert len(names) == 34  # 25 common + 9 co-simulation
    return set(names)


def pe_tables(data):
    """(exported names, imported DLL names) of a PE32+ image, from its data directories."""
    pe = struct.unpack_from("<I", data, 0x3C)[0]
    assert data[pe:pe + 4] == b"PE\0\0"
    n_sections, opt_size = struct.unpack_from("<H", data, pe + 6)[0], struct.unpack_from("<H", data, pe + 20)[0]
    opt = pe + 24
    assert struct.unpack_from("<H", data, opt)[0] == 0x20B  # PE32+ (64 bit)
    dirs = opt + 112
    sections = [struct.unpack_from("<8sIIII", data, opt + opt_size + 40 * i)
                for i in range(n_sections)]

    def offset(rva):
        for _, vsize, vaddr, rawsize, rawptr in sections:
            if vaddr <= rva < vaddr + max(vsize, rawsize):
                return rva - vaddr + rawptr
        raise ValueError(f"RVA {rva:#x} outside every section")

    def cstr(rva):
        o = offset(rva)
        return data[o:data.index(b"\0", o)].decode()

    exp_rva = struct.unpack_from("<I", data, dirs)[0]
    exports = set()
    if exp_rva:
        e = offset(exp_rva)
        n_names, names_rva = struct.unpack_from("<I", data, e + 24)[0], struct.unpack_from("<I", data, e + 32)[0]
        exports = {cstr(struct.unpack_from("<I", data, offset(names_rva) + 4 * i)[0]) for i in range(n_names)}
    imp_rva = struct.unpack_from("<I", data, dirs + 8)[0]
    imports = set()
    o = offset(imp_rva) if imp_rva else None
    while o is not None:
        name_rva = struct.unpack_from("<I", data, o + 12)[0]
        if not name_rva:
            break
        imports.add(cstr(name_rva))
        o += 20
    return exports, imports


@pytest.fixture(scope="module")
def mingw():
    cc = build_c.mingw()
    if cc is None:
        pytest.skip(f"{build_c.MINGW_CC} is not installed ({build_c.MINGW_HINT}): the native "
                    "FMUs are built with linux64 binaries only")
    return cc


@pytest.mark.parametrize("native", NATIVE)
def test_win64_dll_exports_every_fmi2_function(fmu_dir, mingw, native):
    model = native[:-4]
    with zipfile.ZipFile(fmu_dir / native) as z:
        dll = z.read(f"binaries/win64/{model}.dll")
    exports, imports = pe_tables(dll)
    assert exports == fmi2_functions()  # all of them, and nothing of the runtime's internals
    assert {i.lower() for i in imports} <= {"kernel32.dll", "msvcrt.dll"}, imports


@pytest.mark.subprocess
def test_pe_reader_agrees_with_objdump(fmu_dir, mingw, tmp_path):
    """The export table read above is the one binutils reads."""
    objdump = shutil.which(OBJDUMP)
    if objdump is None:
        pytest.skip(f"{OBJDUMP} is not installed (apt-get install binutils-mingw-w64-x86-64)")
    with zipfile.ZipFile(fmu_dir / "AgvPlantC.fmu") as z:
        dll = tmp_path / "AgvPlantC.dll"
        dll.write_bytes(z.read("binaries/win64/AgvPlantC.dll"))
    text = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    table = text.split("[Ordinal/Name Pointer] Table")[1]
    assert set(re.findall(r"\[\s*\d+\]\s+(fmi2\w+)", table)) == pe_tables(dll.read_bytes())[0]


def wine():
    """Debian's wine64 loader (package wine64: /usr/lib/wine/wine64), or wine64/wine on PATH."""
    for cand in ("/usr/lib/wine/wine64", shutil.which("wine64"), shutil.which("wine")):
        if cand and os.access(cand, os.X_OK):
            return cand
    return None


@pytest.mark.subprocess
@pytest.mark.slow
def test_native_system_runs_under_wine(fmu_dir, mingw, tmp_path, tmp_path_factory):
    """The C host and the FMUs' win64 DLLs under Wine, 40 s of the lemniscate, against the
    same plan run natively on Linux. Bound 1e-9 m in drive-unit position (the bound this
    project uses between FMI masters, issue #4): the Windows binaries call the Windows C
    library's sin, cos, tanh, atan2 and pow (here Wine's msvcrt), which round the last bit
    differently from glibc's in some cases; measured 2.5e-16 m, torques within 7e-13 N.m."""
    loader = wine()
    if loader is None:
        pytest.skip("Wine is not installed (apt-get install wine64)")
    exe = tmp_path / "agv_system_host.exe"
    subprocess.run([mingw, "-std=c99", "-O2", "-Wall", "-Werror", "-D__USE_MINGW_ANSI_STDIO=1",
                    f"-I{build_c.fmi_headers()}", str(HOST), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    linux_host = tmp_path / "agv_system_host"
    subprocess.run([build_c.compiler(), "-std=c99", "-O2", f"-I{build_c.fmi_headers()}", str(HOST),
                    "-o", str(linux_host), "-ldl", "-lm"], check=True, capture_output=True, text=True)
    plan = write_plan(native_system("lemniscate"), tmp_path / "plan")
    env = {"WINEPREFIX": str(tmp_path_factory.mktemp("wineprefix")), "WINEDEBUG": "-all",
           "HOME": str(tmp_path), "PATH": "/usr/bin:/bin"}
    # plan-relative paths, so that the plan folder is the Windows host's working directory
    proc = subprocess.run([loader, str(exe), "plan.txt", "win.csv"], capture_output=True, text=True,
                          timeout=600, env=env, cwd=plan.parent)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1] == "finished 40000"
    assert run_host(linux_host, plan, tmp_path / "linux.csv").returncode == 0
    columns, win = read_csv(plan.parent / "win.csv")
    _, lin = read_csv(tmp_path / "linux.csv")
    assert win.shape == lin.shape == (40000, len(columns))
    x, y = columns.index("plant.x_h"), columns.index("plant.y_h")
    d = np.hypot(win[:, x] - lin[:, x], win[:, y] - lin[:, y])
    assert d.max() <= 1e-9, f"max position difference {d.max():.3g} m"
    assert lin[:, x].max() - lin[:, x].min() > 4.0  # it went round the lemniscate


@pytest.mark.subprocess
def test_without_mingw_the_native_fmus_are_linux64_only_with_a_note(fmu_dir, tmp_path, monkeypatch):
    """No cross compiler (here: $AGV_MINGW_CC names none): the build says so and makes the
    linux64 FMU, which validates; its hash differs, so installing MinGW later rebuilds it."""
    monkeypatch.setenv("AGV_MINGW_CC", str(tmp_path / "no-such-compiler"))
    assert build_c.mingw() is None
    # the Python twin it is generated from, with the build's manifest that records it (so the
    # directory is the project's: orchestrator.cosim.fmu_store.claim_dir)
    for name in ("InverseKinematics.fmu", "manifest.json"):
        shutil.copy(fmu_dir / name, tmp_path / name)
    notes = []
    built = build_c.build(["InverseKinematicsC.fmu"], fmu_dir=tmp_path, log=notes.append)
    assert built == ["InverseKinematicsC.fmu"]
    assert any(f"{build_c.MINGW_CC} not found" in n and build_c.MINGW_HINT in n for n in notes), notes
    with zipfile.ZipFile(tmp_path / "InverseKinematicsC.fmu") as z:
        names = z.namelist()
    assert "binaries/linux64/InverseKinematicsC.so" in names
    assert not any(n.startswith("binaries/win64/") for n in names)
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(tmp_path / "InverseKinematicsC.fmu")) == []
    cc = build_c.compiler()
    assert build_c.source_hash("InverseKinematicsC.fmu", cc, tmp_path) != \
        build_c.source_hash("InverseKinematicsC.fmu", cc, tmp_path, win="/usr/bin/true")
