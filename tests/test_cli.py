"""The flexctl command line, end to end on small settings, and every bad input refused up front."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from flexctl.cli import main


def run(*args, timeout=300, env=None, cwd=None):
    return subprocess.run([sys.executable, "-m", "flexctl", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=cwd)


def test_every_command_has_help(capsys):
    for cmd in ([], ["demo"], ["simulate"], ["modes"], ["fmu"], ["fmu", "build"], ["sweep"], ["bench"]):
        assert main([*cmd, "--help"]) == 0
    out = capsys.readouterr().out
    assert "(default: 10.0)" in out                         # defaults are shown
    from flexctl.bench import available_suites

    assert "{" + ",".join(available_suites()) + "}" in out      # bench --suite lists its choices
    assert "timing repeats per benchmark" in out
    assert ".json (metrics" in out                          # simulate says it writes the metrics JSON


@pytest.mark.slow
@pytest.mark.needs_cc
def test_demo_quick(tmp_path):
    proc = run("demo", "--quick", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "Table 1" in proc.stdout and "demo [" in proc.stderr      # table printed, progress shown
    for rel in ("paper/table1.md", "paper/table1.csv", "paper/fig02_link0_modes.png",
                "paper/fig11_position_error_sigma180.png", "modal/mode_shapes.png", "arm.fmu", "index.md"):
        assert (tmp_path / rel).stat().st_size > 100, rel
    index = (tmp_path / "index.md").read_text()
    for written in tmp_path.rglob("*"):
        if written.is_file() and written.name != "index.md":
            assert written.relative_to(tmp_path).as_posix() in index, written


@pytest.mark.needs_cc
def test_simulate(tmp_path):
    proc = run("simulate", "--controller", "sta", "--sigma", "6", "--seed", "3", "--t-end", "4.5",
               "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "status: ok" in proc.stdout
    metrics = json.loads((tmp_path / "sta_sigma6_seed3.json").read_text())
    assert metrics["status"] == "ok" and "peak_torque[1]" in metrics
    # A fixed seed makes the run deterministic: measured 3.6318e-4 rad (seed 4: 2.31e-4, sigma 7: 5.56e-4,
    # sigma 0: 4.5e-5). The engine equals the Python loop to 1e-12, so compilers and libm move this max
    # by far less than the 1 % allowed; a change of gain, disturbance or reference moves it by more.
    assert metrics["precision"] == pytest.approx(3.6318e-4, rel=0.01)
    lines = (tmp_path / "sta_sigma6_seed3.csv").read_text().splitlines()
    assert lines[0].startswith("t,theta[0],theta[1]") and len(lines) == 4501
    assert (tmp_path / "sta_sigma6_seed3.png").stat().st_size > 5000
    from flexctl import load_result

    b = load_result(tmp_path / "sta_sigma6_seed3.npz")
    assert b.metadata["seed"] == 3 and b.metadata["gains"]["k2"] == 110.0
    assert b.metrics()[0].precision == pytest.approx(metrics["precision"])


def test_modes(tmp_path, capsys):
    assert main(["modes", "--theta2", "0", "--joints", "locked", "--plot", str(tmp_path / "m.png")]) == 0
    out = capsys.readouterr().out
    assert "| 0 | 0.4381 |" in out and "| 3 | 16.1190 |" in out
    assert (tmp_path / "m.png").exists()


def test_modes_plot_without_suffix_says_what_it_wrote(tmp_path, capsys):
    assert main(["modes", "--plot", str(tmp_path / "m")]) == 0
    assert f"written to {tmp_path / 'm.png'}" in capsys.readouterr().out
    assert (tmp_path / "m.png").exists() and not (tmp_path / "m").exists()


@pytest.mark.slow
@pytest.mark.needs_cc
def test_fmu_build(tmp_path, capsys):
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"mp": 0.2}))
    assert main(["fmu", "build", "--fmi-version", "3", "--params", str(params), "-o", str(tmp_path / "a.fmu")]) == 0
    assert (tmp_path / "a.fmu").stat().st_size > 1000
    from fmpy import read_model_description

    md = read_model_description(str(tmp_path / "a.fmu"))
    assert md.fmiVersion == "3.0"


@pytest.mark.slow
@pytest.mark.needs_cc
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


def test_bench(plant_bench, monkeypatch, capsys):
    """`flexctl bench` runs the suites it is given and prints their table (the plant suite's rows are
    run once per session, shared with test_bench); its progress goes to stderr."""
    import flexctl.bench
    from flexctl.bench import format_table

    monkeypatch.setattr(flexctl.bench, "run_suites", plant_bench.replay)
    assert main(["bench", "--suite", "plant", "--repeats", "1"]) == 0
    assert plant_bench.calls == [(["plant"], 1)]
    out, err = capsys.readouterr()
    assert out == format_table(plant_bench.rows) + "\n" and "plant rhs call" in out
    assert err == "running suite plant ...\n"


# ------------------------------------------------------------------ bad input
BAD_INPUTS = [
    # issue 12, item 1: refused like simulate refuses them, not "error" rows
    (["sweep", "--controllers", "pid"], "unknown controller 'pid'"),
    (["sweep", "--controllers", "sta", "--t-end", "1", "--out", "sw"], "--t-end must be > 4 s"),
    # item 2: --out or -o where a file stands
    (["simulate", "--controller", "sta", "--out", "afile"], "--out 'afile' is a file, not a folder"),
    (["sweep", "--out", "afile"], "--out 'afile' is a file, not a folder"),
    (["demo", "--out", "afile"], "--out 'afile' is a file, not a folder"),
    (["fmu", "build", "-o", "afile/x.fmu"], "is a file, not a folder"),
    (["modes", "--plot", "afile/m.png"], "is a file, not a folder"),
    # item 4: messages name the option
    (["simulate", "--controller", "sta", "--t-end", "0.1", "--out", "o"], "--t-end must be > 4 s"),
    (["simulate", "--controller", "sta", "--t-end", "1e9", "--out", "o"], "--t-end must be <= 3600 s"),
    (["simulate", "--controller", "sta", "--seed", "-1"], "argument --seed: must be an integer >= 0"),
    (["bench", "--repeats", "0"], "argument --repeats: must be an integer >= 1"),
    (["bench", "--repeats", "-1"], "argument --repeats: must be an integer >= 1"),
    # and the same kind of trap elsewhere
    (["simulate", "--controller", "pid"], "invalid choice: 'pid'"),
    (["simulate", "--controller", "sta", "--sigma", "-1"], "argument --sigma: must be a finite number >= 0"),
    (["simulate", "--controller", "sta", "--sigma", "nan"], "argument --sigma"),
    (["simulate", "--controller", "sta", "--mp", "-0.1"], "argument --mp"),
    (["simulate", "--controller", "sta", "--ei-scale", "0"], "argument --ei-scale: must be a finite number > 0"),
    (["simulate"], "the following arguments are required: --controller"),
    (["sweep", "--sigma", "0,x"], "expected comma-separated numbers"),
    (["sweep", "--sigma", "-5", "--seeds", "1"], "argument --sigma"),
    (["sweep", "--seeds", "0"], "argument --seeds: must be an integer >= 1"),
    (["sweep", "--seeds", "1,1"], "seeds must not repeat"),
    (["sweep", "--workers", "0"], "argument --workers"),
    (["sweep", "--mp", "0.1,-1"], "argument --mp"),
    (["modes", "--params", "nonexistent.json"], "cannot read --params file"),
    (["modes", "--params", "bad.json"], "ArmParameters.EI1 must be > 0, got -1.0"),
    (["modes", "--joints", "clamped"], "invalid choice: 'clamped'"),
    (["modes", "--theta2", "inf"], "argument --theta2"),
    (["modes", "--plot", "m.txt"], "--plot must end in .png or .pdf or .svg"),
    (["fmu", "build", "--fmi-version", "4", "-o", "x.fmu"], "invalid choice: 4"),
    (["fmu", "build", "-o", "x.zip"], "-o/--output must end in .fmu"),
    (["fmu", "build", "--params", "bad.json", "-o", "x.fmu"], "ArmParameters.EI1 must be > 0"),
    (["bench", "--suite", "nope"], "invalid choice: 'nope'"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    # second pass: accepted silently before, but cannot be right
    (["sweep", "--sigma", "0,6,0", "--seeds", "1"], "argument --sigma: values must not repeat"),
    (["sweep", "--mp", "0.1,0.1"], "argument --mp: values must not repeat"),
    (["sweep", "--ei-scale", "1,1.0"], "argument --ei-scale: values must not repeat"),
    (["fmu", "build-controller", "--gain", "k1=1", "--gain", "k1=2", "-o", "c.fmu"], "--gain k1 is given twice"),
    (["fmu", "build-ssp", "--ts", "0.01", "--t-end", "0.005", "-o", "l.ssp"], "t_end"),
    (["tune", "--t-end", "3"], "argument --t-end: must be a finite number > 4, got '3'"),
]


def test_tune_t_end_parses():
    """``tune --t-end`` had a rule ("> 4") the number parser did not know: every value crashed."""
    from flexctl.cli import build_parser

    assert build_parser().parse_args(["tune", "--t-end", "5"]).t_end == 5.0


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A folder holding a file ``afile`` and a bad params file; the test runs inside it."""
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "bad.json").write_text('{"EI1": -1}')
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _tree(path: Path) -> set[str]:
    return {p.relative_to(path).as_posix() for p in path.rglob("*")}


@pytest.mark.parametrize("args,message", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_is_one_line_status_2_nothing_written(args, message, workdir, capsys):
    before = _tree(workdir)
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("flexctl: error: ") and message in lines[0], lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert _tree(workdir) == before


@pytest.mark.slow
def test_bad_input_through_the_real_command(workdir):
    """The installed entry point behaves the same: one line, status 2, no traceback, no file."""
    before = _tree(workdir)
    for args in (["sweep", "--controllers", "pid", "--out", "sw"], ["simulate", "--controller", "sta", "--out", "afile"]):
        proc = run(*args, cwd=workdir)
        assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr
        assert "Traceback" not in proc.stderr
    assert _tree(workdir) == before


@pytest.mark.slow
def test_no_compiler_fails_before_any_work(workdir, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(workdir / "empty-bin"))
    monkeypatch.delenv("CC", raising=False)
    before = _tree(workdir)
    for args in (["demo", "--out", "out"], ["fmu", "build", "-o", "x.fmu"]):
        assert main(args) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and "needs a C compiler" in err[0] and "no C compiler found" in err[0], err
    assert _tree(workdir) == before
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env["PATH"] = str(workdir / "empty-bin")
    proc = run("demo", "--out", "out", env=env, cwd=workdir)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "C compiler" in proc.stderr
    assert _tree(workdir) == before


@pytest.mark.needs_cc
def test_simulate_of_a_diverged_run_says_why_and_when(tmp_path, capsys):
    """NF-SMC at sigma = 120 leaves the model's range at t = 1.006 s (default exact model): stdout, the JSON and the PNG say so;
    the JSON is strict JSON (NaN as null, never the string "nan")."""
    assert main(["simulate", "--controller", "nfsmc", "--sigma", "120", "--t-end", "4.5",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "status: diverged" in out and "precision [rad]: n/a (the run diverged)" in out
    assert "diverged at t = 1.006 s" in out and "tip deflection beyond the model's range" in out
    text = (tmp_path / "nfsmc_sigma120_seed0.json").read_text()
    assert '"nan"' not in text and "NaN" not in text
    m = json.loads(text)
    assert m["status"] == "diverged" and m["t_diverged"] == pytest.approx(1.006)
    assert "tip deflection beyond the model's range" in m["message"]
    assert m["precision"] is None


def test_interrupted_sweep_prints_the_exact_command_that_resumes_it(tmp_path, monkeypatch, capsys):
    """Ctrl-C after some runs: the message names the saved runs and a command that, run as printed,
    makes only the missing runs."""
    import importlib
    import shlex

    sw = importlib.import_module("flexctl.sweep")      # the module (flexctl.sweep is also the function)

    real = sw.sweep

    def interrupted(grid, **kw):            # the first seed's runs finish, then Ctrl-C
        real(sw.SweepGrid(controllers=grid.controllers, sigma=grid.sigma, seeds=grid.seeds[:1], mp=grid.mp,
                          ei_scale=grid.ei_scale, t_end=grid.t_end, options=grid.options), **kw)
        raise KeyboardInterrupt

    out = tmp_path / "my sweep"
    argv = ["sweep", "--controllers", "sta", "--sigma", "0,20", "--seeds", "2", "--mp", "0.1,0.105",
            "--t-end", "4.5", "--workers", "1", "--quiet", "--out", str(out)]
    monkeypatch.setattr(sw, "sweep", interrupted)
    assert main(argv) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("flexctl: interrupted") and "4 of 8 runs" in err[0]
    cmd = [line for line in err if line.strip().startswith("flexctl sweep ")]
    assert len(cmd) == 1, err
    words = shlex.split(cmd[0])
    monkeypatch.setattr(sw, "sweep", real)
    assert main(words[1:]) == 0
    assert "4 runs made, 4 found" in capsys.readouterr().out


# ------------------------------------------------------------------ the arm options
def test_modes_of_a_three_link_arm_from_links_or_a_json_file(tmp_path, capsys):
    from flexctl import ArmParameters, modal_analysis

    assert main(["modes", "--links", "3", "--joints", "locked"]) == 0
    out = capsys.readouterr().out
    f = modal_analysis(ArmParameters.uniform(3, model="exact"), joints="locked").frequencies_hz
    assert f"| 5 | {f[5]:.4f} |" in out and "| 6 |" not in out
    path = tmp_path / "arm.json"
    path.write_text(ArmParameters.uniform(3, model="exact").replace(EI3=2.0).to_json())
    assert main(["modes", "--params", str(path), "--joints", "locked"]) == 0
    f2 = modal_analysis(ArmParameters.uniform(3, model="exact", EI3=2.0), joints="locked").frequencies_hz
    assert f"| 5 | {f2[5]:.4f} |" in capsys.readouterr().out
    assert main(["modes", "--model", "exact"]) == 0           # the paper arm, exact energy: the notes' numbers
    assert "| 3 | 29.2922 |" in capsys.readouterr().out


@pytest.mark.parametrize("argv,words", [
    (["modes", "--links", "3", "--model", "first_order"], ["--model first_order", "two-link"]),
    (["modes", "--links", "9"], ["--links must be from 1 to 6, got 9"]),
    (["modes", "--links", "0"], ["--links", "integer >= 1"]),
    (["modes", "--links", "2", "--params", "a.json"], ["--links 2 and --params", "give one"]),
    (["modes", "--model", "lumped"], ["--model", "invalid choice"]),
])
def test_bad_arm_options_are_one_line_naming_the_option(argv, words, tmp_path, capsys):
    assert main([*argv, *(["--out", str(tmp_path / "o")] if argv[0] != "modes" else [])]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    assert not (tmp_path / "o").exists()


def test_params_file_errors_name_the_option_and_the_field(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text('{"EI3": -1.0, "n_modes": 2, "model": "exact", "l3": 0.5}')
    assert main(["modes", "--params", str(path)]) == 2
    err = capsys.readouterr().err
    assert "--params file" in err and "EI3" in err


@pytest.mark.needs_cc
def test_a_three_link_arm_runs_through_simulate(tmp_path, capsys):
    """The engine runs n-link arms: the paper's move (0.5 rad on every joint in 3 s) overloads link 0 of a
    three-link chain, and the run says so, naming every link's deflection and the model's range."""
    assert main(["simulate", "--controller", "sta", "--links", "3", "--t-end", "4.5", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "status: diverged" in out and "tip_deflection[2]" in out and "exact model is valid" in out
    record = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert record["status"] == "diverged", record
