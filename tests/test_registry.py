"""The one controller table (flexctl.laws.registry): every key works everywhere.

One parametrised test drives each registered key through the compiled engine
against the Python law and through the command line (``simulate``, ``sweep``,
``tune``, ``atlas``, ``fmu build-controller``, the FMU's C law against the
Python block) with short horizons and tiny budgets; the others
hold the derived views (engine kinds, gain sets, CLI choices, labels) and the
generated C constants to the registry and to the law classes.
"""

import contextlib
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

import flexctl
from flexctl import engine
from flexctl.controllers.block import ControlLaw
from flexctl.cli import build_parser, main
from flexctl.laws import registry
from flexctl.laws.registry import (LAWS, REGISTRY, c_constants, controller_keys, entry, gain_layout, gain_offsets,
                                   key_of, kinds, label, law_code, make_block)
from flexctl.native.codes import CONTROL_HEADER
from flexctl.loops import simulate_batch
from flexctl.native.codegen import control_headers, model_headers
from flexctl.params import ArmParameters
from flexctl.reference import disturbance, trajectory
from flexctl.results import load_result
from flexctl.tune import SPACES, UNTUNED

KEYS = controller_keys()
LABELS = {"sta": "STA", "nfsmc": "NF-SMC", "smc": "SMC", "pd": "CT-PD", "composite": "composite SMC"}
HEADER = Path(flexctl.__file__).parent.parent / "fmu" / "arm_control.h"


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


# ------------------------------------------------------ every key, everywhere
@pytest.mark.parametrize("key", KEYS)
def test_every_key_runs_through_the_engine_simulate_sweep_tune_atlas_and_fmu(key, tmp_path):
    e = entry(key)
    # the engine: the C twin of the registered law equals the Python law over 1 s of the move, sigma = 20
    block = make_block(key, ArmParameters(model="first_order"))
    assert type(block.law) is e.law and engine.law_spec(block.law).kind == e.kind
    assert tuple(block.law.gain_names) == e.gain_names(block.law.model.n_delta)
    T = np.arange(0.0, 1.0, 1e-3)
    d = np.stack([disturbance(T, 20.0, seed=1, Tw=1e-3, scaling="acceleration")])
    c = simulate_batch(block, T, d, arm=ArmParameters(model="first_order"))
    p = simulate_batch(block, T, d, arm=ArmParameters(model="first_order"), backend="python")
    assert not c.diverged[0] and not p.diverged[0]
    np.testing.assert_allclose(c.theta, p.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.tip_deflection, p.tip_deflection, rtol=0, atol=1e-12)
    assert 0.0 < c.theta[0, -1, 0] < 0.5           # the move 0 -> 0.5 rad (tf = 3 s) is under way

    # simulate: the move reaches 0.5 rad within 1e-2 rad, the files name the controller by its label
    status, out, err = _cli(["simulate", "--controller", key, "--t-end", "4.5", "--out", str(tmp_path / "sim")])
    assert status == 0, err
    metrics = json.loads((tmp_path / "sim" / f"{key}_sigma0_seed0.json").read_text())
    assert metrics["status"] == "ok" and metrics["precision"] < 1e-2
    saved = load_result(tmp_path / "sim" / f"{key}_sigma0_seed0.npz")
    assert saved.metadata["controller"] == LABELS[key]
    assert abs(saved.theta[0, -1, 0] - 0.5) < 1e-2

    # sweep: one point, the same metrics as the simulate run (the same engine run)
    status, out, err = _cli(["sweep", "--controllers", key, "--sigma", "0", "--seeds", "1", "--t-end", "4.5",
                             "--workers", "1", "--quiet", "--out", str(tmp_path / "sweep")])
    assert status == 0, err
    rows = [json.loads(x) for x in (tmp_path / "sweep" / "runs.jsonl").read_text().splitlines()]
    assert [r["controller"] for r in rows] == [key]
    assert rows[0]["status"] == "ok" and rows[0]["precision"] == metrics["precision"]

    # tune: the untuned gains and one Sobol point, one seed on a three-sigma axis
    status, out, err = _cli(["tune", "--controller", key, "--candidates", "1", "--refine", "0", "--seeds", "1",
                             "--t-end", "4.5", "--workers", "1", "--quiet", "--out", str(tmp_path / "tune")])
    assert status == 0, err
    assert out.startswith(f"{key}: breaking sigma")
    tuned = json.loads((tmp_path / "tune" / f"tuned_{key}.json").read_text())
    assert set(tuned["search_point"]) == set(SPACES[key])

    # atlas: the untuned gains on one plant of the uncertainty box
    status, out, err = _cli(["atlas", "--controller", key, "--gain-set", "untuned", "--plants", "sobol:1",
                             "--t-end", "7", "--workers", "1", "--quiet", "--out", str(tmp_path / "atlas")])
    assert status == 0, err
    rows = [json.loads(x) for x in (tmp_path / "atlas" / "runs.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["controller"] == key and rows[0]["label"] == LABELS[key]

    # the controller FMU: its C law equals the Python block at two samples (the second after one Euler update)
    status, out, err = _cli(["fmu", "build-controller", "--controller", key, "-o", str(tmp_path / f"{key}.fmu")])
    assert status == 0, err
    fmu_tau, py_tau = _fmu_and_block_torques(tmp_path / f"{key}.fmu", make_block(key), tmp_path / "fmu")
    np.testing.assert_allclose(fmu_tau, py_tau, rtol=1e-10, atol=1e-12)
    assert np.all(np.abs(py_tau) > 1e-6)                    # the law acts


def _fmu_and_block_torques(path, block, unzipdir, Ts=1e-3):
    """Torques of a controller FMU (fmpy, FMI 2) and of the Python block at t = 0 and t = Ts, same inputs."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    unz = extract(path, unzipdir=unzipdir)
    md = read_model_description(unz)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    rng = np.random.default_rng(5)
    ys = [rng.normal(0.0, 0.2, len(inputs)) * np.where([n.startswith(("delta", "ddelta")) for n in inputs], 0.01, 1)
          for _ in range(2)]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="c")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    got = []
    for k, y in enumerate(ys):
        fmu.setReal([vr[n] for n in inputs], list(y))
        got.append(fmu.getReal([vr["tau[0]"], vr["tau[1]"]]))
        if k == 0:
            fmu.doStep(0.0, Ts)
    fmu.terminate()
    fmu.freeInstance()
    x, want = np.zeros(block.nstates), []
    for k, y in enumerate(ys):
        r = np.concatenate(trajectory(k * Ts))
        u = np.array([dict(zip(inputs, y)).get(n, 0.0) for n in block.input_labels[:len(inputs)]] + list(r))
        assert block.input_labels[:len(inputs)] == inputs
        want.append(block.output(k * Ts, x, u)[:2])
        x = block.dynamics(k * Ts, x, u)
    return np.array(got), np.array(want)



# ------------------------------------------------------------ the table
def test_labels_are_todays_strings_and_keys_round_trip():
    assert KEYS == tuple(LABELS)
    assert {k: label(k) for k in KEYS} == LABELS
    assert all(key_of(label(k)) == k for k in KEYS)
    with pytest.raises(ValueError, match=r"controller must be one of sta, nfsmc, smc, pd, composite, got 'lqr'"):
        entry("lqr")
    with pytest.raises(ValueError, match="'PID'"):
        key_of("PID")


def test_the_table_is_read_only():
    with pytest.raises(TypeError):
        REGISTRY["lqr"] = REGISTRY["sta"]                   # type: ignore[index]
    with pytest.raises(TypeError):
        entry("sta").defaults["lam"] = 1.0                  # type: ignore[index]
    with pytest.raises(AttributeError):
        entry("sta").label = "x"                            # type: ignore[misc]


def test_derived_views_read_the_registry():
    from flexctl.convergence import CONVERGENCE_CONTROLLERS
    from flexctl.gain_sets import CONTROLLER_NAMES
    from flexctl.robustness.runs import CONTROLLERS as ATLAS
    from flexctl.runner import CONTROLLERS as RUNNER

    assert RUNNER == CONVERGENCE_CONTROLLERS == CONTROLLER_NAMES == LABELS
    assert {k: v for k, v in ATLAS.items() if v[2] is None} == {k: (LABELS[k], k, None) for k in KEYS}
    assert ATLAS["sta+zvd"] == ("STA + ZVD", "sta", "ZVD") and ATLAS["sta+ei"] == ("STA + EI", "sta", "EI")
    assert engine.KINDS == kinds() == {"SMCLaw": 0, "STALaw": 1, "SaturatedSTALaw": 2, "NFSMCLaw": 3,
                                       "CompositeLaw": 4}
    assert set(SPACES) == set(KEYS) == set(UNTUNED)


def test_cli_choices_are_the_keys():
    ap = build_parser()
    sub = next(a for a in ap._actions if a.dest == "command").choices
    flag = lambda cmd, dest: next(a for a in sub[cmd]._actions if a.dest == dest)  # noqa: E731
    assert tuple(flag("simulate", "controller").choices) == KEYS
    assert tuple(flag("tune", "controller").choices) == KEYS + ("all",)
    assert flag("sweep", "controllers").type(",".join(KEYS)) == list(KEYS)
    status, _, err = _cli(["sweep", "--controllers", "lqr"])
    assert status == 2 and "choose from sta, nfsmc, smc, pd, composite" in err


def test_defaults_are_the_untuned_gain_set_and_the_blocks_defaults():
    from flexctl.gain_sets import gains, load_gain_sets
    from flexctl.paper import NF_GAINS, SMC_GAINS, STA_GAINS

    stored = load_gain_sets(stored=True)
    shipped = {"sta": {"lam": 5.0, "k1": 15.0, "k2": 110.0, "phi": 0.0},      # the untuned sets as shipped before
               "nfsmc": {"lam": 5.0, "K": 10.0, "gamma": 50.0, "spread": 0.5, "kf": 2.0, "phi_f": 0.05},
               "smc": {"lam": 5.0, "K": 0.0, "kc": 5.0, "phi": 0.0}, "pd": {"lam": 5.0, "K": 10.0},
               "composite": {"lam": 5.0, "k1": 15.0, "k2": 110.0, "phi": 0.0, "zeta_f": 2 ** -0.5}}
    assert {k: list(entry(k).defaults.items()) for k in KEYS} == {k: list(v.items()) for k, v in shipped.items()}
    for k in KEYS:
        e = entry(k)
        assert gains(k, "untuned") == dict(e.defaults)
        assert "gains" not in stored[k]["untuned"]              # one place: the registry
        law = make_block(k).law
        for name, value in e.defaults.items():              # what the factory made of them
            if name in law.defaults:
                np.testing.assert_array_equal(law.defaults[name], value)
    assert (STA_GAINS, NF_GAINS, SMC_GAINS) == tuple(dict(entry(k).defaults) for k in ("sta", "nfsmc", "smc"))
    # the untuned gains in the tuning coordinates (Levant's rule: L = (k1 / 1.5)^2 = 100)
    assert UNTUNED["sta"] == {"lam": 5.0, "L": 100.0, "phi": 0.0}
    assert UNTUNED["composite"] == {"lam": 5.0, "K": 0.0, "L": 100.0, "zeta_f": 2 ** -0.5}
    # the block of a key with no gains given is the factory's own
    a, b = make_block("composite"), flexctl.controllers.composite_smc(dt=1e-3)
    assert a.params.keys() == b.params.keys()
    assert all(np.array_equal(a.params[n], b.params[n]) for n in a.params)


# ------------------------------------------------------------ C constants
def _eval(expr: str, consts: dict[str, int]) -> int:
    for name in sorted(consts, key=len, reverse=True):
        expr = re.sub(rf"\b{name}\b", str(consts[name]), expr)
    if not re.fullmatch(r"[\d\s()+*]+", expr):
        raise AssertionError(f"unresolved constant in {expr!r}")
    return int(eval(expr))                                   # digits, + and * only


def _defines(text: str, nl: int, nd: int) -> dict[str, int]:
    consts = {"CTRL_NL": nl, "ARM_ND": nd}
    for name, expr in re.findall(r"^#define (CTRL_(?:G|N_GAINS)_\w+|CTRL_G_LAM|CTRL_N_KINDS) (.+?)(?:\s*/\*.*)?$",
                                 text, flags=re.M):
        consts[name] = _eval(expr, consts)
    consts.update({n: int(v) for n, v in re.findall(r"^\s+(CTRL_[A-Z_]+) = (\d+)", text, flags=re.M)})
    return consts


@pytest.mark.parametrize("nl,nd", [(2, 4), (3, 6), (1, 1)])
def test_generated_c_constants_are_the_laws_gain_layouts(nl, nd):
    got = _defines(c_constants(), nl, nd)
    for code in LAWS:
        offsets = gain_offsets(code.name, nl, nd)
        names = gain_layout(code.name, nd)
        assert got[f"CTRL_N_GAINS_{code.prefix}"] == nl * len(names)
        assert got[code.enum] == code.kind
        for name, first in offsets.items():
            if name == "lam":
                assert got["CTRL_G_LAM"] == first == 0
            elif re.fullmatch(r"G\d+", name):
                assert got[f"CTRL_G_{code.prefix}_G"] + nl * int(name[1:]) == first
            else:
                assert got[f"CTRL_G_{code.prefix}_{name.upper()}"] == first
    assert got["CTRL_N_KINDS"] == len(LAWS)


def test_c_constants_are_generated_not_written_by_hand():
    """fmu/arm_control.h includes the generated header and defines no kind or gain offset itself; the compiled
    engine's ctrl_n_gains is the layout's size."""
    text = HEADER.read_text()
    assert f'#include "{CONTROL_HEADER}"' in text
    assert not re.search(r"^#define CTRL_(G_|N_KINDS|N_GAINS)", text, flags=re.M)
    assert not re.search(r"CTRL_SMC = 0", text)
    assert control_headers() == {CONTROL_HEADER: c_constants().encode()}
    assert CONTROL_HEADER in model_headers()
    lib = engine.engine_library(2)
    for code in LAWS:
        assert lib.engine_n_gains(code.kind) == 2 * len(gain_layout(code.name, 4))
    assert lib.engine_n_gains(len(LAWS)) == -1


def test_the_engine_packs_gains_in_the_registry_layout():
    """pack_gains puts gain j of a law at gain_offsets (what ctrl_law reads through CTRL_G_*), and each law
    class's gain names are its C twin's layout."""
    for k in KEYS:
        law = make_block(k).law
        spec = engine.law_spec(law)
        n, nd = law.n_links, law.model.n_delta
        marked = {g: np.full(n, float(i + 1)) for i, g in enumerate(law.gain_names)}
        flat = engine.pack_gains(spec, marked)
        for i, (g, first) in enumerate(gain_offsets(law, n, nd).items()):
            assert flat[first:first + n].tolist() == [float(i + 1)] * n, (k, g)
        assert flat.size == spec.n_gains == n * len(gain_layout(law, nd))
    from flexctl.laws.super_twisting import SaturatedSTALaw

    for code in LAWS:
        law = SaturatedSTALaw() if code.name == "SaturatedSTALaw" else next(
            make_block(k).law for k in KEYS if type(make_block(k).law).__name__ == code.name)
        assert tuple(law.gain_names) == gain_layout(code.name, law.model.n_delta)


def test_law_without_c_twin_is_named():
    class MyLaw(ControlLaw):
        pass

    with pytest.raises(ValueError, match="no C twin of MyLaw"):
        law_code(MyLaw)
    assert registry.law_code(make_block("pd").law).enum == "CTRL_SMC"
