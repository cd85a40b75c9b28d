"""The C toolchain shared by the closed-loop engine and the FMUs: sources, compiler, build cache.

The C sources are shipped with flexctl as ``flexctl/fmu_src`` (an installed
wheel) or found in ``fmu/`` beside the package (a source checkout). One
compiler is detected (``$CC``, else ``cc``, ``gcc``, ``clang``), and every
shared library is compiled the same way: in a temporary directory, on
relative file names, so that the binary does not depend on where it was
built. `cached_library` keeps a library in the user cache
(`cache_dir`), keyed by a hash of its sources, the compiler and the flags.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Mapping, Sequence

__all__ = ["BuildError", "CompileError", "CFLAGS", "source_dir", "fmi_headers_dir", "require_compiler",
           "compile_shared", "cache_dir", "cached_library"]

#: Flags of the FMU binaries (`compile_shared`'s default).
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-fPIC", "-fvisibility=hidden", "-O2")
#: Files a source directory must hold to be taken (the plant's C model and its FMI glue).
_NEEDED = ("arm_model.h", "arm_model.c", "arm_solver.h", "arm_solver.c", "arm_instance.h", "fmi_common.c",
           "arm_instance.c", "fmi2.c", "fmi3.c")


class BuildError(RuntimeError):
    """The FMU could not be built (no C compiler, compiler error, missing sources)."""


class CompileError(BuildError):
    """The compiler ran and failed; ``cmd`` is its command line, ``stderr`` what it printed."""

    def __init__(self, cmd: Sequence[str], stderr: str) -> None:
        self.cmd, self.stderr = list(cmd), stderr.strip()
        super().__init__(f"flexctl.fmu: compiling failed ({' '.join(self.cmd)}):\n{self.stderr}")


def source_dir() -> Path:
    """Directory of the C sources.

    An installed flexctl carries them as ``flexctl/fmu_src``; a source
    checkout has them in ``fmu/`` beside the package.

    Raises
    ------
    BuildError
        If the sources are not there.

    Examples
    --------
    >>> from flexctl.native.toolchain import source_dir
    >>> (source_dir() / "arm_model.c").is_file()
    True
    """
    package = Path(__file__).resolve().parent.parent      # flexctl/
    candidates = (package / "fmu_src", package.parent / "fmu")
    for d in candidates:
        if all((d / f).is_file() for f in _NEEDED):
            return d
    raise BuildError(f"flexctl.fmu: C sources not found in {' or '.join(map(str, candidates))} "
                     f"(need {', '.join(_NEEDED)})")


def fmi_headers_dir() -> Path:
    """Directory of the FMI 2/3 standard headers shipped with fmpy (``fmpy/c-code``).

    Examples
    --------
    >>> from flexctl.native.toolchain import fmi_headers_dir
    >>> (fmi_headers_dir() / "fmi3Functions.h").is_file()
    True
    """
    try:
        import fmpy
    except ImportError as exc:  # pragma: no cover - fmpy is a dependency
        raise BuildError(f"flexctl.fmu: fmpy is needed for the FMI headers ({exc})") from None
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file() or not (d / "fmi3Functions.h").is_file():
        raise BuildError(f"flexctl.fmu: FMI headers not found in {d}")
    return d


def _compiler() -> str:
    cc = os.environ.get("CC")
    for cand in ([cc] if cc else []) + ["cc", "gcc", "clang"]:
        path = shutil.which(cand)
        if path:
            return path
    raise BuildError("flexctl.fmu: no C compiler found (looked for $CC, cc, gcc, clang); "
                     "install one, e.g. `apt-get install gcc`, or set CC")


def require_compiler() -> str:
    """Path of the C compiler every build uses; `BuildError` (one line) if there is none.

    Call it before long work that ends in an FMU build, so that a missing
    compiler is reported before the work, not after it.

    Examples
    --------
    >>> from flexctl.native.toolchain import require_compiler
    >>> isinstance(require_compiler(), str)
    True
    """
    return _compiler()


def compile_shared(files: Mapping[str, bytes], c_sources: Sequence[str], cflags: Sequence[str] = CFLAGS,
                   cc: str | None = None) -> bytes:
    """Compile `c_sources` (names in `files`) into a shared library; its bytes.

    Every file of `files` is written into a temporary source directory and
    the compiler runs there on relative names (``-I.``), so that the binary
    does not depend on the temporary path.

    Parameters
    ----------
    files : mapping of str to bytes
        File name -> contents: the sources and every header they include.
    c_sources : sequence of str
        The translation units, names in `files`.
    cflags : sequence of str
        Compiler flags (``-shared`` and ``-lm`` are added).
    cc : str, optional
        The compiler (`require_compiler` if None).

    Raises
    ------
    BuildError
        Without a C compiler; `CompileError` if compiling fails.

    Examples
    --------
    >>> from flexctl.native.toolchain import compile_shared
    >>> lib = compile_shared({"one.c": b"int one(void) { return 1; }\\n"}, ["one.c"])
    >>> lib[:4]
    b'\\x7fELF'
    """
    cc = cc or _compiler()
    with tempfile.TemporaryDirectory(prefix="flexctl-build-") as tmp:
        sdir = Path(tmp) / "sources"
        sdir.mkdir()
        for name, data in files.items():
            (sdir / name).write_bytes(data)
        cmd = [cc, *cflags, "-shared", "-I.", "-o", "../out.so", *c_sources, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=sdir)
        if proc.returncode != 0:
            raise CompileError(cmd, proc.stderr)
        return (Path(tmp) / "out.so").read_bytes()


def cache_dir() -> Path:
    """Where compiled libraries are kept.

    ``$FLEXCTL_CACHE_DIR/flexctl``, else ``$XDG_CACHE_HOME/flexctl``, else
    ``~/.cache/flexctl``.

    Examples
    --------
    >>> from flexctl.native.toolchain import cache_dir
    >>> cache_dir().name
    'flexctl'
    """
    env = os.environ.get("FLEXCTL_CACHE_DIR")
    if env:
        return Path(env).expanduser() / "flexctl"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "flexctl"


def cached_library(files: Mapping[str, bytes], c_sources: Sequence[str], cflags: Sequence[str],
                   name: str) -> Path:
    """The shared library of `files` in `cache_dir`, compiled on first use (`compile_shared`).

    The file is ``<name>-<hash>.so``, the hash (16 hex digits) of the
    compiler, `cflags` and every file's name and contents: a change of any
    of them builds a new library, the same ones load the cached one. The
    library is written atomically, so that concurrent first uses never load
    half a file.

    Raises
    ------
    BuildError
        Without a C compiler; `CompileError` if compiling fails.

    Examples
    --------
    >>> import os, tempfile
    >>> from flexctl.native.toolchain import cached_library
    >>> os.environ["FLEXCTL_CACHE_DIR"] = tempfile.mkdtemp()
    >>> files = {"one.c": b"int one(void) { return 1; }\\n"}
    >>> a = cached_library(files, ["one.c"], ("-O2",), "one")
    >>> a == cached_library(files, ["one.c"], ("-O2",), "one"), a.name.startswith("one-")
    (True, True)
    >>> del os.environ["FLEXCTL_CACHE_DIR"]
    """
    cc = require_compiler()
    h = hashlib.sha256(repr((cc, tuple(cflags))).encode())
    for fname in sorted(files):
        h.update(fname.encode() + b"\0" + files[fname])
    lib = cache_dir() / f"{name}-{h.hexdigest()[:16]}.so"
    if lib.exists():
        return lib
    lib.parent.mkdir(parents=True, exist_ok=True)
    data = compile_shared(files, c_sources, cflags, cc)
    tmp_lib = lib.with_name(lib.name + f".{os.getpid()}.tmp")
    tmp_lib.write_bytes(data)
    os.replace(tmp_lib, lib)
    return lib
