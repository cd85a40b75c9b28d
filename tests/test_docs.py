"""The documentation site builds with warnings as errors."""

import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_sphinx_build_warning_free(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           str(DOCS), str(tmp_path / "html")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    index = (tmp_path / "html" / "index.html").read_text()
    assert "flexctl" in index
    assert (tmp_path / "html" / "api" / "plant.html").exists()


def test_dask_extra_exists_and_the_sweeps_tutorial_names_it():
    import tomllib

    root = DOCS.parent
    extras = tomllib.loads((root / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(req.startswith("dask[distributed]") for req in extras["dask"])
    tutorial = (DOCS / "tutorials" / "sweeps-on-dask.md").read_text()
    assert 'pip install "flexctl[dask]"' in tutorial and "160 runs" in tutorial


def test_fmpy_tutorial_sets_every_fmu_input():
    from flexctl.plant import plant_signals

    text = (DOCS / "tutorials" / "fmu-cosimulation.md").read_text()
    for name in plant_signals().names("inputs"):
        assert f'"{name}"' in text, name
