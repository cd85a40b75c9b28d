"""Animations of the flexible arm: a GIF (matplotlib + pillow) with the links drawn from their mode shapes.

Each frame draws both links as the assumed-mode deflection field
``w_i(x, t) = sum_j phi_ij(x) delta_ij(t)`` along the link, carried by the
joint angles and by link 0's tip slope (the kinematics of
`flexctl.FlexibleArm.link_tips`), and the tip's path so far. Deflections are
drawn magnified (``scale``; 1 = true size), the magnification printed in the
title. ``flexctl animate RUN`` animates a run saved by ``flexctl simulate``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["animate_run", "animate_result", "frame_indices", "MAX_FPS"]

#: Highest frame rate of a GIF: viewers show frames shorter than 20 ms at 100 ms.
MAX_FPS = 50.0


def frame_indices(nt: int, t: np.ndarray, fps: float, speed: float = 1.0) -> np.ndarray:
    """Sample indices of the frames: one every ``speed / fps`` seconds of simulated time.

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.animate import frame_indices
    >>> t = np.arange(0, 2, 1e-3)
    >>> len(frame_indices(t.size, t, fps=10))
    20
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be > 0, got {fps!r}")
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be > 0, got {speed!r}")
    times = np.arange(t[0], t[nt - 1] + 1e-12, speed / fps)
    return np.unique(np.clip(np.searchsorted(t[:nt], times - 1e-12), 0, nt - 1))


def animate_run(path: str | Path, t: np.ndarray, theta: np.ndarray, delta: np.ndarray, arm: Any = None,
                fps: float = 10.0, speed: float = 1.0, scale: float = 3.0, title: str = "",
                n_points: int = 21) -> int:
    """Write a GIF of one run; returns the number of frames.

    Parameters
    ----------
    path : str or Path
        The ``.gif`` to write.
    t : ndarray, shape (nt,)
    theta : ndarray, shape (nt, n_links)
        Joint angles [rad].
    delta : ndarray, shape (nt, n_delta)
        Modal coordinates.
    arm : FlexibleArm or ArmParameters, optional
        The arm (mode shapes, lengths).
    fps : float
        Frames per second of the GIF.
    speed : float
        Simulated seconds per second of GIF.
    scale : float
        Magnification of the deflections in the drawing (>= 1).
    title : str
        Prefix of each frame's title.
    n_points : int
        Points drawn along each link.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from flexctl.animate import animate_run
    >>> t = np.arange(0, 1, 1e-2); th = np.zeros((t.size, 2)); d = np.zeros((t.size, 4))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     animate_run(os.path.join(tmp, "a.gif"), t, th, d, fps=5)
    5
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    from ..sim.metrics import resolve_arm, tip_path
    from ..analysis.modal import link_points

    p = Path(path)
    if p.suffix.lower() != ".gif":
        raise ValueError(f"path must end in .gif, got {str(path)!r}")
    if not (np.isfinite(scale) and scale >= 1):
        raise ValueError(f"scale must be >= 1, got {scale!r}")
    if np.isfinite(fps) and fps > MAX_FPS:
        raise ValueError(f"fps must be <= {MAX_FPS:g} (a GIF frame lasts at least 20 ms in viewers), got {fps!r}")
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise ValueError(f"n_points must be an int >= 2, got {n_points!r}")
    a = resolve_arm(arm)
    t = np.asarray(t, dtype=float)
    theta, delta = np.asarray(theta, dtype=float), np.asarray(delta, dtype=float)
    n = a.n_links
    if theta.shape != (t.size, n) or delta.shape != (t.size, a.n_delta):
        raise ValueError(f"theta must have shape ({t.size}, {n}) and delta ({t.size}, {a.n_delta}), "
                         f"got {theta.shape} and {delta.shape}")
    nt = t.size
    finite = np.flatnonzero(~(np.all(np.isfinite(theta), axis=1) & np.all(np.isfinite(delta), axis=1)))
    if finite.size:                      # a diverged run: animate up to its last finite sample
        nt = int(finite[0])
        if nt < 1:
            raise ValueError("the run has no finite sample to draw")
    frames = frame_indices(nt, t, fps, speed)
    tip = tip_path(a, theta[:nt], scale * delta[:nt])      # the drawn tip: deflections magnified like the links
    reach = float(np.sum(a._lengths))
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.set_xlim(-0.3 * reach, 1.15 * reach)
    ax.set_ylim(-0.3 * reach, 1.15 * reach)
    ax.set_aspect("equal")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    ax.grid(True, alpha=0.3)
    lines = [ax.plot([], [], f"C{i}-", lw=3, label=f"link {i}")[0] for i in range(n)]
    (trace,) = ax.plot([], [], "k:", lw=1, label=f"tip path (deflection x{scale:g})" if scale != 1 else "tip path")
    ax.plot([0], [0], "ko")
    ax.legend(loc="lower right", fontsize=8)
    writer = PillowWriter(fps=fps)
    p.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(fig, str(p), dpi=80):
        for k in frames:
            q = np.concatenate((theta[k], scale * delta[k]))
            for line, pts in zip(lines, link_points(a, q, n_points)):
                line.set_data(pts[:, 0], pts[:, 1])
            trace.set_data(tip[:k + 1, 0], tip[:k + 1, 1])
            ax.set_title(f"{title}  $t$ = {t[k]:.2f} s  (deflection x{scale:g})", fontsize=9)
            writer.grab_frame()
    plt.close(fig)
    return int(frames.size)


def animate_result(run: str | Path, out: str | Path | None = None, index: int = 0, **kwargs: Any) -> tuple[Path, int]:
    """Animate a run saved by ``flexctl simulate`` (its ``.npz``, or the folder holding one).

    Returns
    -------
    (Path, int)
        The GIF written (default: next to the ``.npz``) and its number of frames.

    Raises
    ------
    ValueError
        If `run` is not a saved result (the message names it).
    """
    from ..sim.loops import BatchResult
    from ..sim.results import load_result

    src = Path(run)
    if src.is_dir():
        found = sorted(src.glob("*.npz"))
        if not found:
            raise ValueError(f"RUN {str(run)!r} is a folder without a saved run (.npz)")
        src = found[0]
    if not src.is_file():
        raise ValueError(f"RUN {str(run)!r} does not exist")
    try:
        res = load_result(src)
    except Exception as exc:            # not an npz of flexctl, truncated, ...
        raise ValueError(f"RUN {str(run)!r} is not a result saved by flexctl: {exc}") from None
    arm = _saved_arm(getattr(res, "metadata", None) or {}, run)
    if isinstance(res, BatchResult):
        nb = len(res.theta)
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < nb:
            raise ValueError(f"index must be a run of RUN {str(run)!r}, in [0, {nb - 1}], got {index!r}")
        t, theta, delta = res.t, res.theta[index], res.delta[index]
    else:
        r = res.response
        if r is None:
            raise ValueError(f"RUN {str(run)!r} holds no trajectory: the run diverged inside python-control "
                             f"({res.message})")
        t = np.asarray(r.time)
        n = sum(1 for name in r.output_labels if name.startswith("theta["))
        theta = np.column_stack([r.outputs[f"theta[{i}]"] for i in range(n)])
        nd = sum(1 for name in r.output_labels if name.startswith("delta["))
        delta = np.column_stack([r.outputs[f"delta[{j}]"] for j in range(nd)])
    gif = Path(out) if out is not None else src.with_suffix(".gif")
    return gif, animate_run(gif, t, theta, delta, arm, title=src.stem, **kwargs)


def _saved_arm(meta: dict[str, Any], run: str | Path) -> Any:
    """The true plant of a saved run: its ``mp`` and ``ei_scale`` metadata (None or absent: nominal) applied
    to its nominal ``arm`` metadata (`flexctl.runner.simulate_case` writes it for a non-default arm)."""
    from ..model.params import ArmParameters
    from .cases import true_arm

    if not isinstance(meta, dict) or (meta.get("mp") is None and meta.get("ei_scale") is None
                                      and meta.get("arm") is None):
        return None
    mp, ei = meta.get("mp"), meta.get("ei_scale")
    try:
        nominal = None if meta.get("arm") is None else ArmParameters.from_dict(meta["arm"])
        return true_arm(None if mp is None else float(mp), 1.0 if ei is None else float(ei), nominal)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"RUN {str(run)!r}: bad mp/ei_scale/arm metadata (mp = {mp!r}, ei_scale = {ei!r}): {exc}"
                         ) from None
