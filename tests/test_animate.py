"""GIF animations of the arm (flexctl.animate) and ``flexctl animate RUN``."""

import numpy as np
import pytest
from PIL import Image

from flexctl.animate import animate_result, animate_run, frame_indices
from flexctl.cli import main
from flexctl.controllers import super_twisting
from flexctl.loops import simulate_batch


def _frames(path):
    with Image.open(path) as im:
        return im.n_frames


def test_gif_is_written_with_the_expected_number_of_frames(tmp_path):
    T = np.arange(0, 2.0, 1e-3)
    b = simulate_batch(super_twisting(), T, np.zeros((2, T.size)))
    n = animate_run(tmp_path / "arm.gif", T, b.theta[0], b.delta[0], fps=10)
    assert n == 20 == len(frame_indices(T.size, T, 10))      # 2 s at 10 frames per simulated second
    assert _frames(tmp_path / "arm.gif") == 20
    assert animate_run(tmp_path / "fast.gif", T, b.theta[0], b.delta[0], fps=10, speed=2.0) == 10


def test_animate_command_on_a_saved_run(tmp_path, capsys):
    T = np.arange(0, 1.0, 1e-3)
    b = simulate_batch(super_twisting(), T, np.zeros((1, 2, T.size)))
    run = b.save(tmp_path / "run.npz", metadata={"mp": 0.1, "ei_scale": 1.0})
    assert main(["animate", str(run), "--fps", "5"]) == 0
    assert _frames(tmp_path / "run.gif") == 5
    assert "5 frames" in capsys.readouterr().out
    gif, n = animate_result(tmp_path, tmp_path / "again.gif", fps=4)
    assert n == 4 and _frames(gif) == 4


@pytest.mark.parametrize("argv,word", [(["animate", "missing.npz"], "does not exist"),
                                       (["animate", "RUNFILE", "--out", "x.png"], "--out"),
                                       (["animate", "RUNFILE", "--fps", "0"], "fps"),
                                       (["animate", "RUNFILE", "--fps", "100"], "fps must be <= 50")])
def test_animate_user_errors_are_one_line_and_status_2(tmp_path, capsys, argv, word):
    T = np.arange(0, 0.1, 1e-3)
    run = simulate_batch(super_twisting(), T, np.zeros((1, 2, T.size))).save(tmp_path / "r.npz")
    argv = [str(run) if a == "RUNFILE" else (str(tmp_path / a) if a.endswith((".npz", ".png")) else a)
            for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and word in err
    assert not list(tmp_path.glob("*.gif")) and not list(tmp_path.glob("*.png"))


def test_bad_arguments_name_the_field(tmp_path):
    t = np.arange(0, 1, 0.1)
    with pytest.raises(ValueError, match="gif"):
        animate_run(tmp_path / "a.png", t, np.zeros((10, 2)), np.zeros((10, 4)))
    with pytest.raises(ValueError, match="delta"):
        animate_run(tmp_path / "a.gif", t, np.zeros((10, 2)), np.zeros((10, 3)))
    with pytest.raises(ValueError, match="scale"):
        animate_run(tmp_path / "a.gif", t, np.zeros((10, 2)), np.zeros((10, 4)), scale=0.5)
    with pytest.raises(ValueError, match="n_points"):
        animate_run(tmp_path / "a.gif", t, np.zeros((10, 2)), np.zeros((10, 4)), n_points=1)
    with pytest.raises(ValueError, match="fps must be <= 50"):      # a GIF frame lasts >= 20 ms
        animate_run(tmp_path / "a.gif", t, np.zeros((10, 2)), np.zeros((10, 4)), fps=200)


def test_documented_workflow_simulate_then_animate(tmp_path, capsys):
    """``flexctl simulate --controller sta --out r && flexctl animate r/<file>.npz``: a run saved without
    --mp stores mp = None, which must mean the nominal payload."""
    out = tmp_path / "r"
    assert main(["simulate", "--controller", "sta", "--t-end", "4.5", "--out", str(out)]) == 0
    (npz,) = out.glob("*.npz")
    capsys.readouterr()
    assert main(["animate", str(npz), "--fps", "2"]) == 0, capsys.readouterr().err
    assert _frames(npz.with_suffix(".gif")) == 9


def test_tip_path_is_drawn_at_the_scale_of_the_links(tmp_path, monkeypatch):
    """The traced tip path ends where the drawn (magnified) link 1 ends, in every frame."""
    from matplotlib.animation import PillowWriter

    T = np.arange(0, 1.0, 1e-3)
    b = simulate_batch(super_twisting(), T, np.zeros((1, 2, T.size)))
    seen = []

    def grab(self, **kw):
        ax = self.fig.axes[0]
        lines = {ln.get_label(): np.asarray(ln.get_xydata()) for ln in ax.lines}
        tip = [v for k, v in lines.items() if k.startswith("tip path")][0]
        seen.append(np.abs(tip[-1] - lines["link 1"][-1]).max())

    monkeypatch.setattr(PillowWriter, "grab_frame", grab)
    monkeypatch.setattr(PillowWriter, "finish", lambda self: None)
    animate_run(tmp_path / "a.gif", T, b.theta[0], b.delta[0], fps=5, scale=3.0)
    assert len(seen) == 5 and max(seen) < 1e-12
    assert np.abs(b.delta[0]).max() > 1e-3          # the deflection is not negligible, so scale matters


def test_saved_runs_without_a_trajectory_or_that_run_are_refused_in_one_line(tmp_path, capsys):
    from flexctl.loops import LoopResult

    empty = LoopResult("diverged", None, "ModelValidityError: tip deflection beyond the model's range").save(
        tmp_path / "empty.npz")
    assert main(["animate", str(empty)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no trajectory" in err
    T = np.arange(0, 0.1, 1e-3)
    run = simulate_batch(super_twisting(), T, np.zeros((1, 2, T.size))).save(tmp_path / "r.npz")
    with pytest.raises(ValueError, match="index must be a run"):
        animate_result(run, index=3)


def test_a_three_link_run_is_animated_with_one_line_per_link(tmp_path):
    from flexctl import ArmParameters

    p = ArmParameters.uniform(3, model="exact")
    t = np.arange(0, 1, 1e-2)
    theta = np.column_stack([0.5 * t, 0.2 * t, -0.3 * t])
    delta = np.zeros((t.size, 6))
    delta[:, 0] = 0.01 * np.sin(10 * t)
    n = animate_run(tmp_path / "three.gif", t, theta, delta, arm=p, fps=10)
    assert n == frame_indices(t.size, t, 10, 1.0).size and Image.open(tmp_path / "three.gif").n_frames == n
    with pytest.raises(ValueError, match=r"theta must have shape \(100, 3\)"):
        animate_run(tmp_path / "bad.gif", t, theta[:, :2], delta, arm=p)
