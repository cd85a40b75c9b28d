"""The example scripts run end to end and write what they promise."""

import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


# modes.csv of the default arm at theta[1] = 0, as the example writes it (6 decimals): joints free,
# then locked. docs/model.md prints the frequencies to 4 decimals (the locked 16.119 to 3).
MODES_CSV = [
    ("free", 0, 1.419869, 0.027398), ("free", 1, 2.647356, 0.012718),
    ("free", 2, 16.118666, 0.010159), ("free", 3, 29.292233, 0.202196),
    ("locked", 0, 0.438134, 0.009039), ("locked", 1, 1.972811, 0.010931),
    ("locked", 2, 2.668917, 0.012892), ("locked", 3, 16.118995, 0.010151),
]
FIGURES = {"bode.png": (1440, 780), "mode_shapes.png": (840, 1104), "frequency_map.png": (840, 540)}  # px, 120 dpi


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_modal_analysis_example(tmp_path, capsys):
    module = runpy.run_path(str(EXAMPLES / "modal_analysis.py"))
    out = module["main"](str(tmp_path))
    assert sorted(p.name for p in out.iterdir()) == sorted([*FIGURES, "modes.csv"])     # nothing else
    for name, size in FIGURES.items():
        w, h = _png_size(out / name)
        assert (out / name).stat().st_size > 20_000 and (w, h) == size, (name, w, h)
    rows = (out / "modes.csv").read_text().splitlines()
    assert rows[0] == "joints,mode,frequency_hz,damping_ratio" and len(rows) == 1 + len(MODES_CSV)
    printed = capsys.readouterr().out.splitlines()
    for row, (joints, mode, f, zeta), line in zip(rows[1:], MODES_CSV, printed):
        got = row.split(",")
        assert got[:2] == [joints, str(mode)], row                  # modes numbered from 0, like the signals
        assert float(got[2]) == pytest.approx(f, abs=1.5e-6) and float(got[3]) == pytest.approx(zeta, abs=1.5e-6), row
        assert line == f"joints {joints:6s} mode {mode}: {float(got[2]):9.4f} Hz  zeta = {float(got[3]):.4f}"
    assert printed[len(MODES_CSV):] == [f"plots written to {out.resolve()}"]
    # the documented frequencies (docs/model.md, "Joints free at theta2 = 0: ... locked: ...")
    docs = (EXAMPLES.parent / "docs" / "model.md").read_text().replace("\n  ", " ")
    for joints in ("free", "locked"):
        want = [f"{f:.4f}" for j, _, f, _ in MODES_CSV if j == joints]
        if joints == "locked":
            want[-1] = want[-1][:-1]
        assert ", ".join(want) in docs, (joints, want)


@pytest.mark.needs_cc
def test_model_mismatch_example_prints_the_table_of_the_controller_docs(capsys):
    module = runpy.run_path(str(EXAMPLES / "model_mismatch.py"))
    table = module["main"]()
    docs = (EXAMPLES.parent / "docs" / "controllers.md").read_text()
    assert table in docs
    assert "diverges at 7.0 s" in table.splitlines()[2]          # NF-SMC at mp = 0.105 kg, within the 10 s
