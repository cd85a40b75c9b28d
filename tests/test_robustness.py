"""The uncertainty box and the robustness atlas."""

import math

import numpy as np
import pytest

from flexctl import ArmParameters
from flexctl.robustness import DEFAULT_BOX, REFERENCE_FRICTION, Axis, UncertaintyBox


# ------------------------------------------------------------------ the box
def test_default_box_is_the_issue_box():
    nominal = ArmParameters()
    bounds = {a.name: (a.low, a.high, a.fields) for a in DEFAULT_BOX.axes}
    assert bounds == {"payload": (0.5, 1.5, ("mp",)), "EI0": (0.8, 1.2, ("EI1",)), "EI1": (0.8, 1.2, ("EI2",)),
                      "hubs": (0.8, 1.2, ("Jh1", "Jh2")),
                      "friction": (0.5, 1.5, ("viscous1", "viscous2", "coulomb1", "coulomb2"))}
    assert DEFAULT_BOX.nominal == nominal
    lo = DEFAULT_BOX.plant({a.name: a.low for a in DEFAULT_BOX.axes})
    assert lo.mp == pytest.approx(0.05) and lo.EI1 == lo.EI2 == pytest.approx(0.8)
    assert lo.Jh1 == lo.Jh2 == pytest.approx(0.08)
    assert lo.coulomb1 == pytest.approx(0.0065) and lo.viscous2 == pytest.approx(0.001)
    # the reference Coulomb friction is 2 % of each motor's rating, a third of its peak limit (2.0, 0.8) N m
    ratio = (REFERENCE_FRICTION["coulomb1"] / (2.0 / 3), REFERENCE_FRICTION["coulomb2"] / (0.8 / 3))
    assert ratio == pytest.approx((0.02, 0.02), rel=0.1)


def test_sobol_is_reproducible_and_inside_the_box():
    a, ca = DEFAULT_BOX.sobol(16, seed=3)
    b, cb = DEFAULT_BOX.sobol(16, seed=3)
    c, _ = DEFAULT_BOX.sobol(16, seed=4)
    assert a == b and ca == cb and a != c
    x = np.array([[co[n] for n in DEFAULT_BOX.names] for co in ca])
    lo = np.array([ax.low for ax in DEFAULT_BOX.axes])
    hi = np.array([ax.high for ax in DEFAULT_BOX.axes])
    assert np.all(x >= lo) and np.all(x <= hi)
    # a scrambled Sobol sample of 16 points has one point in each half of every axis, 8 and 8
    assert all(np.sum(col < mid) == 8 for col, mid in zip(x.T, (lo + hi) / 2))
    # the plant is the coordinates applied to the nominal arm
    for p, co in zip(a, ca):
        assert p.mp == pytest.approx(0.1 * co["payload"]) and p.EI2 == pytest.approx(co["EI1"])
        assert p.coulomb2 == pytest.approx(0.005 * co["friction"]) and p.Jh2 == pytest.approx(0.1 * co["hubs"])
    assert DEFAULT_BOX.sobol(5)[1] == DEFAULT_BOX.sobol(8)[1][:5]


def test_corners_count_and_values():
    params, coords = DEFAULT_BOX.corners()
    assert len(params) == 32 and len({p for p in params}) == 32
    assert all(co[n] in (ax.low, ax.high) for co in coords for n, ax in zip(DEFAULT_BOX.names, DEFAULT_BOX.axes))
    params, coords = DEFAULT_BOX.corners(["payload", "EI"])           # a group moves both links' EI
    assert [(c["payload"], c["EI0"], c["EI1"]) for c in coords] == [(0.5, 0.8, 0.8), (0.5, 1.2, 1.2),
                                                                     (1.5, 0.8, 0.8), (1.5, 1.2, 1.2)]
    assert all(c["hubs"] == 1.0 and c["friction"] == 1.0 for c in coords)      # the others nominal
    assert params[3] == ArmParameters(mp=0.15000000000000002, EI1=1.2, EI2=1.2, **REFERENCE_FRICTION)


def test_grid_and_centre():
    params, coords = DEFAULT_BOX.grid(3, fields=["payload", "EI"])
    assert len(params) == 9 and sorted({c["EI0"] for c in coords}) == pytest.approx([0.8, 1.0, 1.2])
    params, coords = DEFAULT_BOX.centre()
    assert len(params) == 1 and params[0].mp == pytest.approx(0.1) and params[0].coulomb1 == pytest.approx(0.013)
    with pytest.raises(ValueError, match=r"axis 'payload': coordinate must lie in \[0.5, 1.5\], got 2.0"):
        DEFAULT_BOX.grid({"payload": (1.0, 2.0)})


def test_relative_and_absolute_bounds():
    rel = UncertaintyBox([Axis("payload", "mp", 0.5, 2.0)], nominal=ArmParameters(mp=0.2))
    ab = UncertaintyBox([Axis("payload", "mp", 0.05, 0.3, relative=False)], nominal=ArmParameters(mp=0.2))
    assert [p.mp for p in rel.corners()[0]] == pytest.approx([0.1, 0.4])
    assert [p.mp for p in ab.corners()[0]] == pytest.approx([0.05, 0.3])
    assert rel.plant({}).mp == ab.plant({}).mp == 0.2                       # nominal coordinate: 1, or the value
    assert UncertaintyBox({"EI2": (0.9, 1.1)}).corners()[0][1].EI2 == pytest.approx(1.1)


@pytest.mark.parametrize("make,match", [
    (lambda: UncertaintyBox({"EI3": (0.8, 1.2)}), "unknown ArmParameters field 'EI3'"),
    (lambda: UncertaintyBox({"mp": (1.5, 0.5)}), r"Axis 'mp': low must be <= high, got low = 1.5, high = 0.5"),
    (lambda: UncertaintyBox({"EI1": (-0.1, 1.2)}), "factor of the positive field EI1 must be > 0"),
    (lambda: UncertaintyBox({"mp": (-0.5, 1.5)}), "factor of mp must be >= 0"),
    (lambda: UncertaintyBox({"mp": (0.5, math.nan)}), "high must be a finite number"),
    (lambda: UncertaintyBox([Axis("x", "EI1", -1.0, 1.0, relative=False)]), r"ArmParameters.EI1 must be > 0"),
    (lambda: UncertaintyBox([Axis("a", "mp", 0.5, 1.5), Axis("b", "mp", 0.5, 1.5)]), "field mp is on two axes"),
    (lambda: UncertaintyBox({"zeta1": (0.5, 200.0)}), "zeta1 must be < 1"),
    (lambda: Axis("sigma", "mp", 0.5, 1.5), "Axis name must be an identifier other than a table column"),
    (lambda: DEFAULT_BOX.sobol(0), "sobol: n must be an int >= 1, got 0"),
    (lambda: DEFAULT_BOX.corners(["mass"]), "unknown axis 'mass'"),
])
def test_box_validation(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# ------------------------------------------------------------------ the atlas
import json  # noqa: E402
import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402

from flexctl.robustness import atlas, default_plants, make_controller  # noqa: E402
from flexctl.sweep import read_rows  # noqa: E402


def _strip(rows):
    return [json.dumps(r, sort_keys=True) for r in rows]


def test_atlas_reproduces_simulate_batch(tmp_path):
    """The atlas's numbers are those of simulate_batch on the same plant, measured as the issue defines them."""
    from flexctl.gain_sets import controller
    from flexctl.loops import simulate_batch
    from flexctl.reference import disturbance
    from flexctl.shaping import modal_shaper, shaped_trajectory

    plants = DEFAULT_BOX.corners(["payload"])
    res = atlas(["pd", "sta+zvd"], "tuned", plants=plants, sigmas=(0.0, 40.0), seeds=(3,), t_end=10.0,
                out=tmp_path / "a.jsonl", progress=False)
    assert len(res.rows) == 2 * 2 * 2 and res.ran == 8
    T = np.arange(0, 10, 1e-3)
    shaper = modal_shaper("ZVD", modes=(0, 1))
    for r in res.rows:
        kw = {} if r["controller"] == "pd" else {"reference": shaped_trajectory(T, shaper, 0.0, 0.5, 3.0)}
        d = disturbance(T, r["sigma"], seed=3, scaling="acceleration")
        b = simulate_batch(controller("pd" if r["controller"] == "pd" else "sta", "tuned"), T, d,
                           arm=plants.params[r["plant"]], **kw)
        assert r["diverged"] == bool(b.diverged[0])
        assert r["peak_torque"] == np.nanmax(np.abs(b.tau[0]))
        if r["diverged"]:
            assert r["precision"] is None and r["stop"] == b.message[0] and not r["meets_targets"]
            continue
        t_move = 3.0 + (0.0 if r["controller"] == "pd" else shaper.duration)
        window = (b.t >= t_move + 1) & (b.t <= t_move + 5)
        assert r["residual_tip"] == np.max(np.abs(b.tip_deflection[0][window]))
        assert r["precision"] == np.max(np.abs(b.theta[0][b.t >= 6.0] - 0.5))
        assert r["payload"] == plants.coords[r["plant"]]["payload"] and r["friction"] == 1.0
        assert r["meets_targets"] == (r["precision"] <= 1e-3 and r["residual_tip"] <= 3e-3)
    assert sum(not r["diverged"] for r in res.rows) >= 4
    assert "8 runs of 2 controllers" in repr(res) and len(repr(res)) < 200
    # the sigma = 40 disturbance is felt
    by = {(r["controller"], r["plant"], r["sigma"]): r for r in res.rows}
    assert by[("pd", 0, 40.0)]["peak_torque"] != by[("pd", 0, 0.0)]["peak_torque"]


def test_who_failed_on_real_stops(tmp_path):
    """Tuned STA at EI x 0.8 diverges; each stop is classified by the documented rule, recomputed here."""
    from flexctl.gain_sets import controller
    from flexctl.loops import simulate_batch

    plants = DEFAULT_BOX.grid({"payload": (0.5, 1.5), "EI": (0.8,)})
    res = atlas(["sta"], "tuned", plants=plants, t_end=8.0, out=tmp_path / "w.jsonl", progress=False)
    T = np.arange(0, 8, 1e-3)
    for r in res.rows:
        assert r["diverged"] and r["who_failed"] in ("controller", "actuator", "model")
        assert r["precision"] is None and not r["meets_targets"] and 0 < r["t_diverged"] < 8
        b = simulate_batch(controller("sta", "tuned"), T, np.zeros((2, T.size)), arm=plants.params[r["plant"]])
        assert r["stop"] == b.message[0] and r["t_diverged"] == b.t_diverged[0]
        last = b.tau[0][(T >= r["t_diverged"] - 0.5) & (T <= r["t_diverged"])]
        last = last[np.isfinite(last).all(axis=1)]
        saturated = np.max(np.mean(np.abs(last) >= np.array([2.0, 0.8]) * (1 - 1e-12), axis=0)) > 0.5
        expected = ("controller" if r["stop"].startswith("controller's nominal model") else
                    "actuator" if saturated else "model")
        assert r["who_failed"] == expected
        if expected == "model":
            assert "B(q) is not positive definite" in r["stop"] or "beyond the model's range" in r["stop"]


def test_killed_atlas_resumes_to_the_rows_of_an_uninterrupted_one(tmp_path):
    out = tmp_path / "killed.jsonl"
    kw = dict(controllers=["sta", "pd"], gain_set="tuned", sigmas=(0.0, 40.0), seeds=2, t_end=7.0)
    script = textwrap.dedent(f"""
        from flexctl.robustness import atlas, default_plants
        atlas(plants=default_plants(2), out={str(out)!r}, chunk_size=1, progress=False, **{kw!r})
    """)
    env = dict(os.environ, FLEXCTL_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True, env=env)
    deadline = time.time() + 60
    while time.time() < deadline and len(read_rows(out)) < 5 and proc.poll() is None:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_rows(out)
    n = 2 * 4 * 2 * 2
    assert 5 <= len(before) < n, "the atlas was not killed half-way"
    with open(out, "a") as fh:                     # an interrupted write: half a row
        fh.write('{"controller": "st')
    resumed = atlas(plants=default_plants(2), out=out, chunk_size=7, progress=False, **kw)
    assert resumed.skipped == len(before) and resumed.ran == n - len(before)
    rows = read_rows(out)
    assert len(rows) == n and len({r["key"] for r in rows}) == n
    whole = atlas(plants=default_plants(2), out=tmp_path / "whole.jsonl", progress=False, **kw)
    assert _strip(resumed.rows) == _strip(whole.rows)


def test_dask_rows_equal_serial_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    kw = dict(controllers=["smc", "composite"], gain_set="untuned", plants=default_plants(2), sigmas=(0.0, 40.0),
              t_end=8.0, progress=False)
    serial = atlas(out=tmp_path / "serial.jsonl", **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = atlas(out=tmp_path / "dask.jsonl", executor=client.get_executor(), chunk_size=3, **kw)
    assert remote.ran == len(serial.rows) == 16
    assert _strip(remote.rows) == _strip(serial.rows)


def test_controller_table_and_gain_sets():
    sta = make_controller("sta", "tuned")
    assert sta.params["sta_lam"] == pytest.approx(95.73)
    assert make_controller("composite", "untuned").name == "comp"
    with pytest.raises(ValueError, match="the composite SMC has no gain set 'tuned' yet"):
        make_controller("composite", "tuned")
    with pytest.raises(ValueError, match="gain set must be one of"):
        make_controller("pd", "robustest")


@pytest.mark.parametrize("kwargs,match", [
    (dict(controllers=["lqr"]), "controllers must hold names from sta, nfsmc"),
    (dict(sigmas=(0.0, float("nan"))), "sigmas must hold finite numbers >= 0"),
    (dict(seeds=0), "seeds must be a count >= 1"),
    (dict(seeds=(1, 1)), "seeds must not repeat"),
    (dict(sensors="tachometer"), "sensors must be one of ideal, encoder, noisy"),
    (dict(controllers=["sta+zvd"], t_end=8.0), r"t_end must be >= 8.79 s for 'sta\+zvd'"),
    (dict(plants=[1.0]), "plants must be an UncertaintyBox"),
    (dict(executor=object()), "executor must be a concurrent.futures.Executor"),
])
def test_bad_atlas_arguments(kwargs, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        atlas(**{"controllers": ["sta"], "out": tmp_path / "x.jsonl", "progress": False, **kwargs})
    assert not (tmp_path / "x.jsonl").exists()


def test_outputs_table_csv_and_heatmaps(tmp_path):
    res = atlas(["sta", "composite"], "untuned", plants=default_plants(2), sigmas=(0.0, 40.0), t_end=7.0,
                out=tmp_path / "runs.jsonl", progress=False)
    paths = res.write(tmp_path / "out")
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert header[:9] == ["controller", "label", "gain_set", "plant", "payload", "EI0", "EI1", "hubs", "friction"]
    assert {"who_failed", "precision", "residual_tip", "peak_torque", "meets_targets", "stop"} <= set(header)
    assert len(paths["csv"].read_text().splitlines()) == 1 + 16
    summary = paths["summary"].read_text()
    assert "| STA | 8 |" in summary and "| composite SMC | 8 |" in summary
    for key in ("heatmaps_sigma0", "heatmaps_sigma40"):
        assert paths[key].stat().st_size > 20000
    table = res.summary()
    assert [t["runs"] for t in table] == [8, 8]
    assert all(t["diverged"] == t["controller_failed"] + t["actuator_failed"] + t["model_failed"] for t in table)
    scattered = atlas(["pd"], "tuned", plants=DEFAULT_BOX.sobol(4), t_end=8.0, out=tmp_path / "s.jsonl",
                      progress=False)
    assert scattered.plot_heatmaps(tmp_path / "sobol.png").stat().st_size > 10000


# ------------------------------------------------------------------ the command
@pytest.mark.parametrize("argv,match", [
    (["--controller", "sta,lqr"], "argument --controller: unknown controller 'lqr'"),
    (["--controller", "sta,sta"], "controllers must not repeat"),
    (["--gain-set", "robustest", "--controller", "sta"], "--gain-set 'robustest': gain set must be one of"),
    (["--controller", "composite"], "the composite SMC has no gain set 'tuned' yet"),
    (["--gain-set", "paper"], "--gain-set 'paper': no controller has it"),
    (["--plants", "grid:1"], "argument --plants: expected grid, grid:N"),
    (["--plants", "sobol"], "argument --plants"),
    (["--sigma", "0,nan"], "argument --sigma"),
    (["--seeds", "1,1"], "seeds must not repeat"),
    (["--sensors", "strain"], "argument --sensors: invalid choice: 'strain'"),
    (["--controller", "sta+ei", "--t-end", "8"], r"--t-end must be >= 8.79 s for 'sta\+ei'"),
    (["--workers", "0"], "argument --workers: must be an integer >= 1"),
])
def test_atlas_command_refuses_bad_input(argv, match, tmp_path, capsys):
    from flexctl.cli import main

    out = tmp_path / "atlas"
    assert main(["atlas", *argv, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("flexctl: error: ")
    assert pytest.importorskip("re").search(match, err[0]), err[0]
    assert not out.exists()


def test_atlas_command_all_names_what_it_leaves_out(tmp_path, capsys, monkeypatch):
    import flexctl.robustness.runs as runs_module
    from flexctl.cli import main

    seen = {}

    def fake_atlas(controllers, gain_set, **kw):        # record what would run, run nothing
        seen.update(controllers=list(controllers), gain_set=gain_set)
        raise KeyboardInterrupt

    monkeypatch.setattr(runs_module, "atlas", fake_atlas)
    assert main(["atlas", "--gain-set", "tuned", "--out", str(tmp_path), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert seen == {"controllers": ["sta", "nfsmc", "smc", "pd", "sta+zvd", "sta+ei"], "gain_set": "tuned"}
    assert "--controller all leaves out composite: the composite SMC has no gain set 'tuned'" in err
    assert f"Resume with: flexctl atlas --gain-set tuned --out {tmp_path} --quiet" in err


def test_atlas_command_refuses_a_file_as_out(tmp_path, capsys):
    from flexctl.cli import main

    f = tmp_path / "f"
    f.write_text("x")
    assert main(["atlas", "--quick", "--out", str(f), "--quiet"]) == 2
    assert "--out" in capsys.readouterr().err and f.read_text() == "x"


def test_atlas_command_runs_and_resumes(tmp_path, capsys):
    from flexctl.cli import main

    argv = ["atlas", "--controller", "pd", "--plants", "grid:2", "--sigma", "0,40", "--t-end", "8",
            "--out", str(tmp_path), "--quiet"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "| CT-PD | 8 |" in out and "8 runs made, 0 found" in out
    for name in ("runs.jsonl", "atlas.csv", "summary.md", "heatmaps_sigma0.png", "heatmaps_sigma40.png"):
        assert (tmp_path / name).stat().st_size > 100, name
    assert main(argv) == 0
    assert "0 runs made, 8 found" in capsys.readouterr().out


def test_sensors_are_those_of_simulate_batch_seeded_per_run(tmp_path):
    from flexctl.gain_sets import controller
    from flexctl.loops import simulate_batch
    from flexctl.robustness.runs import SENSORS, noise_seed

    nominal = [ArmParameters()]
    rows = {}
    for label in ("ideal", "encoder", "noisy"):
        res = atlas(["sta"], "tuned", plants=nominal, seeds=(0, 1), sensors=label, t_end=8.0,
                    out=tmp_path / f"{label}.jsonl", progress=False)
        rows[label] = res.rows
        assert [r["sensors"] for r in res.rows] == [label, label]
    # sigma = 0: the seed matters only through the measurement noise
    assert rows["ideal"][0]["precision"] == rows["ideal"][1]["precision"]
    assert rows["encoder"][0]["precision"] == rows["encoder"][1]["precision"] != rows["ideal"][0]["precision"]
    assert rows["noisy"][0]["precision"] != rows["noisy"][1]["precision"]
    T = np.arange(0, 8, 1e-3)
    for r in rows["noisy"]:
        b = simulate_batch(controller("sta", "tuned"), T, np.zeros((2, T.size)), arm=nominal[0],
                           sensors=SENSORS["noisy"], noise_seed=noise_seed(r["seed"]))
        assert r["diverged"] == bool(b.diverged[0]) and r["peak_torque"] == np.nanmax(np.abs(b.tau[0]))
    assert SENSORS["noisy"].delay and SENSORS["noisy"].tip_noise().max() == pytest.approx(2e-3)


# ---------------------------------------------------------------- n links
def test_axes_move_any_flat_field_of_an_n_link_nominal():
    three = ArmParameters.uniform(3, model="exact")
    box = UncertaintyBox({"EI3": (0.8, 1.2), "mh3": (0.5, 1.5)}, nominal=three)
    params, coords = box.corners()
    assert len(params) == 4 and {p.EI3 for p in params} == {0.8, 1.2} and {p.mh3 for p in params} == {0.5, 1.5}
    assert all(p.EI2 == three.EI2 for p in params)
    assert box.coordinates(three.replace(EI3=1.1))["EI3"] == pytest.approx(1.1)
    with pytest.raises(ValueError, match="unknown ArmParameters field 'EI4' for a 3-link arm"):
        UncertaintyBox({"EI4": (0.8, 1.2)}, nominal=three)


def test_default_box_of_an_n_link_arm():
    from flexctl.robustness.box import default_box

    assert default_box() is DEFAULT_BOX
    three = ArmParameters.uniform(3, model="exact")
    box = default_box(three)
    assert box.names == ("payload", "EI0", "EI1", "EI2", "hubs") and box.nominal == three
    params, coords = box.grid(3, fields=["payload", "EI"])
    assert len(params) == 9 and all(p.EI1 == p.EI2 == p.EI3 for p in params)
    assert {round(p.Jh3, 12) for p in box.corners(["hubs"])[0]} == {0.08, 0.12}
    exact2 = default_box(ArmParameters(model="exact"))
    assert exact2.names == DEFAULT_BOX.names and exact2.nominal.model == "exact"


def test_an_atlas_nominal_is_in_its_points_and_keys_and_defaults_its_plants():
    from flexctl.robustness.runs import _nominal, _plants, atlas_points

    three = ArmParameters.uniform(3, model="exact")
    plants = _plants(None, three)
    assert len(plants.params) == 25 and set(plants.coords[0]) == {"payload", "EI0", "EI1", "EI2", "hubs"}
    plain = atlas_points(["pd"], "tuned", _plants([ArmParameters()]), [0.0], [0], "ideal", 9.0, 6.0)
    armed = atlas_points(["pd"], "tuned", plants, [0.0], [0], "ideal", 9.0, 6.0, nominal=three)
    assert "nominal" not in plain[0] and "|nominal=" not in plain[0]["key"]
    assert armed[0]["key"].endswith(armed[0]["key"].split("|")[-1]) and "|nominal=" in armed[0]["key"]
    assert _nominal(armed[0]) == three and _nominal(plain[0]) is None
