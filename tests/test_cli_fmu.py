"""``flexctl fmu build-controller`` and ``flexctl fmu build-ssp``: outputs, and user errors in one line."""

import json
import zipfile

import pytest
from fmpy import read_model_description

from flexctl.cli import main

pytestmark = pytest.mark.needs_cc


def test_help(capsys):
    for cmd in (["fmu", "build-controller"], ["fmu", "build-ssp"]):
        assert main([*cmd, "--help"]) == 0
    out = capsys.readouterr().out
    assert "NAME=VALUE[,VALUE]" in out and "--t-end" in out and "--stop-time" not in out


def test_build_controller_with_gains_and_nominal_model(tmp_path, capsys):
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"mp": 0.2}))
    out = tmp_path / "nf.fmu"
    assert main(["fmu", "build-controller", "--controller", "nfsmc", "--gain", "gamma=40", "--gain", "lam=4,6",
                 "--fmi-version", "3", "--params", str(params), "--ts", "0.002", "-o", str(out)]) == 0
    assert f"FMU written to {out}" in capsys.readouterr().out
    md = read_model_description(out)
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert md.fmiVersion == "3.0"
    assert (start["gamma"], start["lam[0]"], start["lam[1]"], start["Ts"]) == (40.0, 4.0, 6.0, 0.002)
    assert "0.2" in zipfile.ZipFile(out).read("sources/arm_data.h").decode()   # the nominal payload


def test_build_ssp(tmp_path, capsys):
    out = tmp_path / "loop.ssp"
    assert main(["fmu", "build-ssp", "--controller", "smc", "--gain", "kc=4", "--t-end", "5",
                 "-o", str(out)]) == 0
    assert f"SSP written to {out}" in capsys.readouterr().out
    with zipfile.ZipFile(out) as z:
        assert sorted(z.namelist()) == ["SystemStructure.ssd", "resources/arm.fmu", "resources/smc.fmu"]
        assert 'stopTime="5.0"' in z.read("SystemStructure.ssd").decode()


@pytest.mark.parametrize("args, words", [
    (["fmu", "build-controller", "--controller", "pid", "-o", "x.fmu"], ["--controller", "pid"]),
    (["fmu", "build-controller", "--gain", "k3=1", "-o", "x.fmu"], ["k3"]),
    (["fmu", "build-controller", "--gain", "k1=-1", "-o", "x.fmu"], ["k1", ">= 0"]),
    (["fmu", "build-controller", "--gain", "k1", "-o", "x.fmu"], ["NAME=VALUE", "'k1'"]),
    (["fmu", "build-controller", "--gain", "k1=1,2,3", "-o", "x.fmu"], ["two", "k1=1,2,3"]),
    (["fmu", "build-controller", "--ts", "0", "-o", "x.fmu"], ["--ts"]),
    (["fmu", "build-controller", "-o", "x.zip"], ["-o/--output", ".fmu"]),
    (["fmu", "build-ssp", "-o", "x.fmu"], ["-o/--output", ".ssp"]),
    (["fmu", "build-ssp", "--stop-time", "-1", "-o", "x.ssp"], ["--stop-time"]),
    (["fmu", "build-ssp", "--params", "missing.json", "-o", "x.ssp"], ["missing.json"]),
])
def test_user_errors_are_one_line_with_status_2(tmp_path, monkeypatch, capsys, args, words):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    for w in words:
        assert w in err[0], (w, err[0])
    assert not any(tmp_path.iterdir())                    # nothing written
