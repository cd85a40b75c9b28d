"""The flexctl command line, end to end on small settings."""

import json
import subprocess
import sys

import pytest

from flexctl.cli import main


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "flexctl", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_every_command_has_help():
    for cmd in ([], ["demo"], ["simulate"], ["modes"], ["fmu"], ["fmu", "build"], ["sweep"], ["bench"]):
        with pytest.raises(SystemExit) as exc:
            main([*cmd, "--help"])
        assert exc.value.code == 0


def test_demo_quick(tmp_path):
    proc = run("demo", "--quick", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "Table 1" in proc.stdout and "demo [" in proc.stderr      # table printed, progress shown
    for rel in ("paper/table1.md", "paper/table1.csv", "paper/fig02_link1_modes.png",
                "paper/fig11_position_error_sigma180.png", "modal/mode_shapes.png", "arm.fmu"):
        assert (tmp_path / rel).stat().st_size > 100, rel


def test_simulate(tmp_path):
    proc = run("simulate", "--controller", "sta", "--sigma", "6", "--seed", "3", "--t-end", "4.5",
               "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "status: ok" in proc.stdout
    metrics = json.loads((tmp_path / "sta_sigma6_seed3.json").read_text())
    assert metrics["status"] == "ok" and metrics["precision"] < 0.05
    lines = (tmp_path / "sta_sigma6_seed3.csv").read_text().splitlines()
    assert lines[0].startswith("t,theta_0,theta_1") and len(lines) == 4501
    assert (tmp_path / "sta_sigma6_seed3.png").stat().st_size > 5000


def test_modes(tmp_path, capsys):
    assert main(["modes", "--theta2", "0", "--joints", "locked", "--plot", str(tmp_path / "m.png")]) == 0
    out = capsys.readouterr().out
    assert "| 1 | 0.4381 |" in out and "| 4 | 16.1190 |" in out
    assert (tmp_path / "m.png").exists()


def test_fmu_build(tmp_path, capsys):
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"mp": 0.2}))
    assert main(["fmu", "build", "--fmi-version", "3", "--params", str(params), "-o", str(tmp_path / "a.fmu")]) == 0
    assert (tmp_path / "a.fmu").stat().st_size > 1000
    from fmpy import read_model_description

    md = read_model_description(str(tmp_path / "a.fmu"))
    assert md.fmiVersion == "3.0"


def test_sweep(tmp_path):
    args = ("sweep", "--controllers", "sta,nfsmc", "--sigma", "0,20", "--seeds", "2", "--t-end", "4.5",
            "--workers", "2", "--out", str(tmp_path))
    proc = run(*args)
    assert proc.returncode == 0, proc.stderr
    assert "8 runs made, 0 found" in proc.stdout
    rows = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(rows) == 8
    assert (tmp_path / "summary.md").exists() and (tmp_path / "robustness.png").exists()
    again = run(*args)
    assert "0 runs made, 8 found" in again.stdout


def test_bench(capsys):
    assert main(["bench", "--suite", "plant", "--repeats", "1"]) == 0
    assert "plant rhs call" in capsys.readouterr().out


@pytest.mark.parametrize("args,message", [
    (["simulate", "--controller", "pid"], "invalid choice: 'pid'"),
    (["simulate", "--controller", "sta", "--t-end", "2"], "PaperSetup.horizon must exceed tf + 1 s"),
    (["simulate", "--controller", "sta", "--sigma", "-1"], "sigma must be >= 0"),
    (["sweep", "--sigma", "0,x"], "expected comma-separated numbers"),
    (["sweep", "--sigma", "-5", "--seeds", "1"], "SweepGrid.sigma must hold finite values >= 0"),
    (["modes", "--params", "/nonexistent/p.json"], "cannot read --params file"),
    (["modes", "--joints", "clamped"], "invalid choice: 'clamped'"),
    (["fmu", "build", "--fmi-version", "4", "-o", "x.fmu"], "invalid choice: 4"),
    (["bench", "--suite", "nope"], "unknown benchmark suite 'nope'"),
])
def test_user_errors_are_one_line(args, message, tmp_path):
    proc = run(*args, "--out", str(tmp_path)) if args[0] in ("simulate", "sweep") else run(*args)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len([line for line in proc.stderr.splitlines() if line.startswith("flexctl")]) >= 1


def test_bad_params_json_is_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"EI1": -1}')
    proc = run("modes", "--params", str(bad))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == "flexctl: error: ArmParameters.EI1 must be > 0, got -1.0"
