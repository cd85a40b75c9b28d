"""The documentation site builds with warnings as errors."""

import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.mark.slow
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


# ------------------------------------------------ every fenced Python block, run as a script
def _python_blocks() -> list[tuple[str, int, str]]:
    """(file, first line, code) of every ```python block of README.md and docs/**/*.md."""
    root = DOCS.parent
    blocks = []
    for path in [root / "README.md", *sorted(DOCS.rglob("*.md"))]:
        if "_build" in path.parts:
            continue
        lines, inside, start, code = path.read_text().splitlines(), False, 0, []
        for n, line in enumerate(lines, start=1):
            fence = line.strip()
            if not inside and fence.startswith("```") and fence[3:].strip().lower() in ("python", "py", "pycon"):
                inside, start, code = True, n + 1, []
            elif inside and fence.startswith("```"):
                blocks.append((path.relative_to(root).as_posix(), start, "\n".join(code) + "\n"))
                inside = False
            elif inside:
                code.append(line)
    return blocks


BLOCKS = _python_blocks()


def test_the_docs_have_python_blocks_to_run():
    files = {f for f, _, _ in BLOCKS}
    assert len(BLOCKS) >= 15 and {"README.md", "docs/getting-started.md",
                                  "docs/tutorials/wire-your-own.md"} <= files


@pytest.mark.slow
@pytest.mark.parametrize("where, start, code", BLOCKS, ids=[f"{f}:{n}" for f, n, _ in BLOCKS])
def test_every_python_block_of_the_docs_runs_as_a_standalone_script(where, start, code, tmp_path,
                                                                     monkeypatch):
    """Each block alone, as a reader would paste it into a file: a fresh namespace named __main__,
    an empty working folder, the Agg backend. A block with >>> prompts is run as a doctest."""
    import doctest

    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    globs = {"__name__": "__main__", "__file__": str(tmp_path / "block.py")}
    try:
        if any(line.lstrip().startswith(">>>") for line in code.splitlines()):
            test = doctest.DocTestParser().get_doctest(code, globs, f"{where}:{start}", where, start - 1)
            runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
            runner.run(test)
            assert runner.failures == 0, f"{where}:{start}: doctest failed"
        else:
            exec(compile("\n" * (start - 1) + code, where, "exec"), globs)    # tracebacks: the .md's lines
    finally:
        plt.close("all")
