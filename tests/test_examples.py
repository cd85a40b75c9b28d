"""The example scripts run end to end and write what they promise."""

import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_modal_analysis_example(tmp_path, capsys):
    module = runpy.run_path(str(EXAMPLES / "modal_analysis.py"))
    out = module["main"](str(tmp_path))
    for name in ("bode.png", "mode_shapes.png", "frequency_map.png", "modes.csv"):
        assert (out / name).stat().st_size > 1000 or name == "modes.csv"
    rows = (out / "modes.csv").read_text().splitlines()
    assert rows[0] == "joints,mode,frequency_hz,damping_ratio" and len(rows) == 9
    assert rows[1].startswith("free,0,1.4198")      # modes numbered from 0, like the signals
    assert "plots written to" in capsys.readouterr().out


def test_model_mismatch_example_prints_the_table_of_the_controller_docs(capsys):
    module = runpy.run_path(str(EXAMPLES / "model_mismatch.py"))
    table = module["main"]()
    docs = (EXAMPLES.parent / "docs" / "controllers.md").read_text()
    assert table in docs
    assert "diverges at 7.0 s" in table.splitlines()[2]          # NF-SMC at mp = 0.105 kg, within the 10 s
