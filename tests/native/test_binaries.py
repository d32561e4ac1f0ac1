"""The native FMUs' Linux binaries load on glibc 2.17 and export only FMI (issue #19, point 4).

Read with pyelftools from every built native FMU: the symbol versions the binary needs
(.gnu.version_r), what it defines (.dynsym) and whether it carries a symbol table beyond
the dynamic one (stripped). The one symbol that needed a newer glibc, pow (GLIBC_2.29), is
bound to its original version (sources/c/agv_pymath.c); that pow must give CPython's float
``**`` doubles bitwise, which the last test checks on this machine.
"""

import ctypes
import io
import math
import random
import re
import struct
import zipfile

import pytest
from elftools.elf.elffile import ELFFile

from orchestrator.cosim.system import NATIVE_TWINS

NATIVE = sorted(NATIVE_TWINS.values())
GLIBC_FLOOR = (2, 17)  # RHEL/CentOS 7: the oldest glibc FMI tools still target


def _elf(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / name) as z:
        data = z.read(f"binaries/linux64/{name[:-4]}.so")
    return ELFFile(io.BytesIO(data))


def needed_versions(elf):
    """{library: [version names]} the binary needs (its .gnu.version_r)."""
    sec = elf.get_section_by_name(".gnu.version_r")
    out = {}
    if sec is not None:
        for verneed, aux in sec.iter_versions():
            out[verneed.name] = [a.name for a in aux]
    return out


def highest_glibc(elf):
    found = [tuple(map(int, m.group(1).split(".")))
             for names in needed_versions(elf).values() for n in names
             for m in [re.fullmatch(r"GLIBC_([\d.]+)", n)] if m]
    return max(found)


@pytest.mark.parametrize("name", NATIVE)
def test_native_binary_needs_at_most_glibc_2_17(fmu_dir, name):
    elf = _elf(fmu_dir, name)
    assert highest_glibc(elf) <= GLIBC_FLOOR, needed_versions(elf)
    libs = set(needed_versions(elf))
    assert libs <= {"libc.so.6", "libm.so.6"}, libs  # nothing else to install on the host


@pytest.mark.parametrize("name", NATIVE)
def test_native_binary_is_stripped_and_exports_only_fmi2(fmu_dir, name):
    elf = _elf(fmu_dir, name)
    assert elf.get_section_by_name(".symtab") is None  # stripped
    defined = {s.name for s in elf.get_section_by_name(".dynsym").iter_symbols()
               if s["st_shndx"] != "SHN_UNDEF" and s.name
               and s["st_info"]["bind"] in ("STB_GLOBAL", "STB_WEAK")}
    assert defined and all(n.startswith("fmi2") for n in defined), sorted(defined)


def test_the_old_pow_is_cpythons_float_pow_bitwise():
    """pow@GLIBC_2.2.5 (what the binaries bind) against CPython's ``x ** y`` (the Python
    twins'): 200000 random bases over 600 binades, squares (what the twins compute) and
    random exponents, compared as bits (tolerance 0: the twins must agree to the bit)."""
    libc = ctypes.CDLL(None)
    libc.dlopen.restype = ctypes.c_void_p
    libc.dlopen.argtypes = (ctypes.c_char_p, ctypes.c_int)
    libc.dlvsym.restype = ctypes.c_void_p
    libc.dlvsym.argtypes = (ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p)
    handle = libc.dlopen(b"libm.so.6", 1)
    address = libc.dlvsym(handle, b"pow", b"GLIBC_2.2.5")
    assert address, "libm has no pow@GLIBC_2.2.5"
    old_pow = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double, ctypes.c_double)(address)
    rng = random.Random(19)
    bits = struct.Struct("<d").pack
    for _ in range(100000):
        x = math.ldexp(rng.random() + 0.5, rng.randint(-300, 300))
        y = rng.uniform(-4.0, 4.0)
        for yy in (2.0, y):
            try:
                expected = x ** yy
            except OverflowError:
                continue
            assert bits(old_pow(x, yy)) == bits(expected), (x, yy)


PYTHON = sorted(NATIVE_TWINS)


@pytest.mark.parametrize("name", PYTHON)
def test_the_guard_needs_no_more_than_pythonfmus_binary_and_exports_only_fmi2(fmu_dir, name):
    """The fixed-parameter guard (binaries/linux64/<id>.so of a pythonfmu FMU,
    sources/c/hosts/pythonfmu_guard.c) is stripped, exports only fmi2* functions, needs only
    libc and at most glibc 2.17 (its dl functions bound to their original versions), so the
    FMU needs what pythonfmu's binary needs; the master still reads that binary's needs."""
    from orchestrator.cosim import binaries
    with zipfile.ZipFile(fmu_dir / name) as z:
        guard = z.read(f"binaries/linux64/{name[:-4]}.so")
        inner = z.read(binaries.guarded_binary(name[:-4]))
        md = z.read("modelDescription.xml")
        assert [m for m, _ in binaries.linux_binaries(z, name[:-4])] == [
            f"binaries/linux64/{name[:-4]}.so", binaries.guarded_binary(name[:-4])]
    elf = ELFFile(io.BytesIO(guard))
    assert elf.get_section_by_name(".symtab") is None
    defined = {s.name for s in elf.get_section_by_name(".dynsym").iter_symbols()
               if s["st_shndx"] != "SHN_UNDEF" and s.name
               and s["st_info"]["bind"] in ("STB_GLOBAL", "STB_WEAK")}
    assert defined == set(binaries.FMI2_FUNCTIONS), sorted(defined ^ set(binaries.FMI2_FUNCTIONS))
    assert set(needed_versions(elf)) == {"libc.so.6"}, needed_versions(elf)
    assert highest_glibc(elf) <= GLIBC_FLOOR <= highest_glibc(ELFFile(io.BytesIO(inner)))
    both = binaries.python_host(md, [guard, inner])
    assert both == binaries.python_host(md, inner) and both.glibcxx  # pythonfmu's needs


@pytest.mark.subprocess
def test_the_guard_compiles_without_a_warning(fmu_dir, tmp_path):
    """The guard's C source, with the table of the FMU with the most fixed parameters (the
    plant), compiles cleanly with the build's flags and -Werror."""
    import subprocess

    from orchestrator.building import build_c, guard
    with zipfile.ZipFile(fmu_dir / "AgvPlant.fmu") as z:
        (tmp_path / "guard_table.h").write_text(guard.table(z.read("modelDescription.xml")))
    proc = subprocess.run([build_c.compiler(), *guard.CFLAGS, "-Werror", f"-I{tmp_path}",
                           f"-I{build_c.fmi_headers()}", str(guard.SOURCE), "-o",
                           str(tmp_path / "g.so")], capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
