"""The notebooks run top to bottom (executed with nbclient, as nbmake does).

Every ``notebooks/*.ipynb`` is executed at a reduced image size
(``NURBSRAY_NB_SIZE``, which the first code cell of each notebook reads),
from the notebooks folder, with the pictures it writes sent to a temporary
folder (``NURBSRAY_NB_FIGURES``), so that the stored ones are left alone.
A cell that raises (the notebooks' own asserts included) fails the test.

The stored notebooks read well without running: they carry their outputs
and stay under 1 MB; the README links each one with a picture that the
notebook itself writes.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.support.paths import REPO_ROOT

NOTEBOOKS = sorted((REPO_ROOT / "notebooks").glob("*.ipynb"))
#: The image size the tests run the notebooks at.
SMALL_SIZE = "64"
#: Largest stored notebook (bytes): the issue's "under 1 MB".
MAX_BYTES = 1_000_000


def _figure(path: Path) -> str:
    """The README picture of a notebook: ``figures/nbNN.png`` for ``NN-name.ipynb``."""
    return f"nb{path.name[:2]}.png"


def _execute(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> object:
    import nbformat
    from nbclient import NotebookClient

    # the kernel is a subprocess: it inherits these
    monkeypatch.setenv("NURBSRAY_NB_SIZE", SMALL_SIZE)
    monkeypatch.setenv("NURBSRAY_NB_FIGURES", str(tmp_path / "figures"))
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
    return nb


def _outputs(nb: object) -> list:
    return [o for c in nb.cells for o in c.get("outputs", [])]  # type: ignore[attr-defined]


# every extra some notebook imports (the notebooks cover the whole package): a missing one skips, with its reason
@pytest.mark.nbmake
@pytest.mark.matplotlib
@pytest.mark.viewer
@pytest.mark.mitsuba
@pytest.mark.trimesh
@pytest.mark.embree
@pytest.mark.ocp
@pytest.mark.rhino3dm
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    nb = _execute(path, tmp_path, monkeypatch)
    assert any(o.get("output_type") in ("display_data", "execute_result") for o in _outputs(nb))
    figure = tmp_path / "figures" / _figure(path)
    if _figure(path) in (REPO_ROOT / "README.md").read_text():
        assert figure.is_file(), f"{path.name} did not write its README picture {figure.name}"


@pytest.mark.nbmake
@pytest.mark.matplotlib
def test_error_vs_runtime_runs_the_quick_bench(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the benchmark's CSV files, notebook 3 runs ``nurbsray bench --quick`` itself and reads what it wrote."""
    path = REPO_ROOT / "notebooks" / "03-error-vs-runtime.ipynb"
    bench = tmp_path / "bench"
    monkeypatch.setenv("NURBSRAY_NB_BENCH", str(bench))
    nb = _execute(path, tmp_path, monkeypatch)
    text = "".join(o.get("text", "") for o in _outputs(nb))
    assert "running nurbsray bench --quick" in text
    assert (bench / "results.csv").is_file() and (bench / "scaling.csv").is_file()
    assert f"{bench}: " in text  # the rows it read came from there


def test_there_are_notebooks() -> None:
    assert NOTEBOOKS, "notebooks/ has no notebook"


def _nb_json(path: Path) -> dict:
    import json

    return json.loads(path.read_text())


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stored_with_outputs_and_small(path: Path) -> None:
    nb = _nb_json(path)
    assert path.stat().st_size < MAX_BYTES, f"{path.name}: {path.stat().st_size} bytes"
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(c.get("execution_count") for c in code), f"{path.name}: not every cell was run"
    assert any(o.get("output_type") in ("display_data", "execute_result") and "image/png" in o.get("data", {})
               for c in code for o in c.get("outputs", [])), f"{path.name}: stored without pictures"
    assert not any(o.get("output_type") == "error" for c in code for o in c.get("outputs", []))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_first_code_cell_sets_the_image_size(path: Path) -> None:
    first = "".join(next(c for c in _nb_json(path)["cells"] if c["cell_type"] == "code")["source"])
    assert re.search(r'^SIZE = int\(os\.environ\.get\("NURBSRAY_NB_SIZE", "\d+"\)\)', first, re.M), first
    assert re.search(r"^import os$", first, re.M), first


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_readme_links_the_notebook_with_its_picture(path: Path) -> None:
    readme = (REPO_ROOT / "README.md").read_text()
    assert f"notebooks/{path.name}" in readme, f"README does not link {path.name}"
    fig = _figure(path)
    assert f"notebooks/figures/{fig}" in readme, f"README shows no picture of {path.name}"
    assert (REPO_ROOT / "notebooks" / "figures" / fig).is_file()
    # written by the notebook itself, not drawn by hand
    assert fig in "".join("".join(c["source"]) for c in _nb_json(path)["cells"])
