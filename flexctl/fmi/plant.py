"""The plant as a native FMU (FMI 2.0 or FMI 3.0, Co-Simulation and Model Exchange), and FMU packaging.

The C sources in ``fmu/`` are the C twin of `flexctl.arm` (see
``fmu/arm_model.h``). `build` bakes the mode data and the constant matrices of
this parameter set into the generated headers (`flexctl.native.codegen`),
writes ``modelDescription.xml`` (`flexctl.fmi.description`), compiles the
binary (`flexctl.native.toolchain`) and zips it all with the sources and the
reference result (`flexctl.fmi.reference`). `package_fmu` is the packaging
that the controller FMUs share.
"""

from __future__ import annotations

import hashlib
import os
import time
import uuid
import zipfile
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..model.arm import FlexibleArm
from ..model.params import ArmParameters
from ..native.codegen import config_header, data_header
from ..native.toolchain import compile_shared, fmi_headers_dir, source_dir
from ..native.variables import arm_parameters, plant_layout
from .description import (MODEL_IDENTIFIER, build_description, fmi_version_number, model_description,
                          source_date_epoch)
from .reference import LS_REF_DIR, ls_ref_manifest, reference_csv, reference_result

__all__ = ["build", "read_sources", "fmu_guid", "package_fmu", "write_zip"]

_STATIC_SOURCES = ("arm_model.h", "arm_model.c", "arm_solver.h", "arm_solver.c",
                   "arm_instance.h", "fmi_common.c", "arm_instance.c")
_FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
_PLATFORM_DIR = {2: "linux64", 3: "x86_64-linux"}


def read_sources(names: Sequence[str], fmi_version: int) -> dict[str, bytes]:
    """The C files `names` of `source_dir`, the FMI glue ``fmi<v>.c`` and the FMI headers, by name.

    Examples
    --------
    >>> from flexctl.fmi.plant import read_sources
    >>> sorted(read_sources(["arm_model.h"], 3))
    ['arm_model.h', 'fmi3.c', 'fmi3FunctionTypes.h', 'fmi3Functions.h', 'fmi3PlatformTypes.h']
    """
    src, hdr = source_dir(), fmi_headers_dir()
    files = {name: (src / name).read_bytes() for name in (*names, f"fmi{fmi_version}.c")}
    files.update({name: (hdr / name).read_bytes() for name in _FMI_HEADERS[fmi_version]})
    return files


def fmu_guid(p: ArmParameters, fmi_version: int, files: Mapping[str, bytes]) -> str:
    """The GUID (FMI 2) or instantiation token (FMI 3): a hash of the parameters, the version and `files`.

    Examples
    --------
    >>> from flexctl import ArmParameters
    >>> from flexctl.fmi.plant import fmu_guid
    >>> g = fmu_guid(ArmParameters(), 2, {"a.c": b""})
    >>> g == fmu_guid(ArmParameters(), 2, {"a.c": b""}) != fmu_guid(ArmParameters(), 3, {"a.c": b""})
    True
    """
    h = hashlib.sha256(p.to_json().encode() + str(fmi_version).encode())
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name])
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def write_zip(out: Path, entries: Mapping[str, bytes], epoch: int) -> None:
    """Write the archive `out`: entries in the given order, every time stamp at `epoch` (deterministic).

    Examples
    --------
    >>> import pathlib, tempfile, zipfile
    >>> from flexctl.fmi.plant import write_zip
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "a.zip"
    >>> write_zip(out, {"b.txt": b"b", "a.txt": b"a"}, 0)
    >>> zipfile.ZipFile(out).namelist()
    ['b.txt', 'a.txt']
    """
    stamp = time.gmtime(max(epoch, 315532800))[:6]   # ZIP time stamps start in 1980
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            info = zipfile.ZipInfo(name, date_time=stamp)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            z.writestr(info, data)


def package_fmu(out: Path, fmi_version: int, files: Mapping[str, bytes], description: bytes, epoch: int,
                extra: Mapping[str, bytes] | None = None) -> None:
    """Compile the ``.c`` files of `files` and zip the FMU: `description`, the binary, ``sources/``
    (and ``sources/buildDescription.xml`` for FMI 3), then `extra` entries."""
    c_sources = [name for name in files if name.endswith(".c")]
    entries = {"modelDescription.xml": description,
               f"binaries/{_PLATFORM_DIR[fmi_version]}/{MODEL_IDENTIFIER}.so": compile_shared(files, c_sources)}
    entries.update({f"sources/{name}": data for name, data in sorted(files.items())})
    if fmi_version == 3:
        entries["sources/buildDescription.xml"] = build_description(c_sources)
    entries.update(extra or {})
    write_zip(out, entries, epoch)


def build(path: str | os.PathLike, params: ArmParameters | Mapping[str, Any] | None = None,
          fmi_version: int = 2) -> Path:
    """Build the plant FMU and write it to `path`.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file to write (parent directories are created).
    params : ArmParameters or dict, optional
        Physical parameters; the De Luca & Siciliano arm by default. The
        mode data are computed from them now and fixed in the FMU.
    fmi_version : {2, 3}
        2: FMI 2.0 Co-Simulation and Model Exchange in one FMU,
        binary in ``binaries/linux64``. 3: FMI 3.0 Co-Simulation and Model
        Exchange, binary in ``binaries/x86_64-linux``,
        ``sources/buildDescription.xml``.

    Returns
    -------
    pathlib.Path
        The FMU written.

    Raises
    ------
    ValueError
        For bad `params` or `fmi_version` (the message names the field).
    BuildError
        If there is no C compiler, or compiling fails.

    Examples
    --------
    >>> import tempfile, zipfile, pathlib
    >>> from flexctl.fmi.plant import build
    >>> out = build(pathlib.Path(tempfile.mkdtemp()) / "arm.fmu", fmi_version=3)
    >>> names = zipfile.ZipFile(out).namelist()
    >>> "binaries/x86_64-linux/flexarm.so" in names, "sources/buildDescription.xml" in names
    (True, True)
    """
    p = arm_parameters(params)
    version = fmi_version_number(fmi_version)
    out = Path(path)
    if out.suffix != ".fmu":
        raise ValueError(f"flexctl.fmu.build: path must end in .fmu, got {str(out)!r}")
    files = read_sources(_STATIC_SOURCES, version)
    files["arm_data.h"] = data_header(FlexibleArm(p)).encode()
    guid = fmu_guid(p, version, files)
    lay = plant_layout(p)
    files["arm_config.h"] = config_header(p, lay, guid).encode()
    epoch = source_date_epoch()
    md = model_description(p, lay, guid, version, [name for name in files if name.endswith(".c")], epoch)
    csv = f"{MODEL_IDENTIFIER}_out.csv"
    package_fmu(out, version, files, md, epoch, {f"{LS_REF_DIR}/fmi-ls-manifest.xml": ls_ref_manifest(csv),
                                                 f"{LS_REF_DIR}/{csv}": reference_csv(*reference_result(p))})
    return out

