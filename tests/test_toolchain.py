"""The C toolchain shared by the engine and the FMUs (flexctl.native.toolchain)."""

import subprocess
import sys
from pathlib import Path

import pytest

import flexctl
from flexctl.native import toolchain

ONE = {"one.c": b"int one(void) { return 1; }\n"}


def test_sources_are_found_beside_the_package_in_a_checkout():
    """The module sits one level deeper than flexctl/fmu.py did: the sources are still fmu/ of the checkout."""
    checkout = Path(flexctl.__file__).resolve().parent.parent
    assert toolchain.source_dir() == checkout / "fmu"


def test_installed_layout_is_found_first(tmp_path):
    """An installed flexctl carries the sources as flexctl/fmu_src: that copy wins over a checkout's fmu/."""
    pkg = tmp_path / "flexctl"
    (pkg / "native").mkdir(parents=True)
    (pkg / "native" / "toolchain.py").write_bytes(Path(toolchain.__file__).read_bytes())
    (pkg / "fmu_src").mkdir()
    for name in toolchain._NEEDED:
        (pkg / "fmu_src" / name).write_text("/* */\n")
    code = ("import importlib.util, sys; spec = importlib.util.spec_from_file_location('tc', sys.argv[1]); "
            "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); print(m.source_dir())")
    out = subprocess.run([sys.executable, "-c", code, str(pkg / "native" / "toolchain.py")],
                         capture_output=True, text=True, check=True).stdout.strip()
    assert Path(out) == pkg / "fmu_src"


def test_missing_sources_name_both_places(tmp_path):
    pkg = tmp_path / "flexctl"
    (pkg / "native").mkdir(parents=True)
    (pkg / "native" / "toolchain.py").write_bytes(Path(toolchain.__file__).read_bytes())
    code = ("import importlib.util, sys; spec = importlib.util.spec_from_file_location('tc', sys.argv[1]); "
            "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); m.source_dir()")
    proc = subprocess.run([sys.executable, "-c", code, str(pkg / "native" / "toolchain.py")],
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert "C sources not found" in proc.stderr and str(pkg / "fmu_src") in proc.stderr


def test_compiling_is_deterministic_and_independent_of_the_temporary_path():
    assert toolchain.compile_shared(ONE, ["one.c"]) == toolchain.compile_shared(ONE, ["one.c"])


def test_a_compiler_error_carries_the_compiler_output():
    with pytest.raises(toolchain.CompileError) as err:
        toolchain.compile_shared({"bad.c": b"int f(void) { return x; }\n"}, ["bad.c"])
    assert isinstance(err.value, toolchain.BuildError)
    assert "bad.c:1" in err.value.stderr and "undeclared" in err.value.stderr and err.value.cmd[-1] == "-lm"
    assert str(err.value).startswith("flexctl.fmu: compiling failed (")


def test_no_compiler_is_one_line(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(toolchain.BuildError) as err:
        toolchain.require_compiler()
    assert "no C compiler found" in str(err.value) and "\n" not in str(err.value)


def test_cache_is_keyed_by_sources_and_flags(monkeypatch, tmp_path):
    monkeypatch.setenv("FLEXCTL_CACHE_DIR", str(tmp_path))
    a = toolchain.cached_library(ONE, ["one.c"], ("-O2",), "one")
    stamp = a.stat().st_mtime_ns
    assert toolchain.cached_library(ONE, ["one.c"], ("-O2",), "one") == a and a.stat().st_mtime_ns == stamp
    b = toolchain.cached_library({"one.c": b"int one(void) { return 2; }\n"}, ["one.c"], ("-O2",), "one")
    c = toolchain.cached_library(ONE, ["one.c"], ("-O1",), "one")
    assert len({a, b, c}) == 3 and all(p.parent == tmp_path / "flexctl" for p in (a, b, c))
    assert not list((tmp_path / "flexctl").glob("*.tmp"))
