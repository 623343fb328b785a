"""The notebooks: committed with outputs that match tools/make_notebooks.py, and executable,
with an image/png output for every figure cell."""

import importlib.util
from pathlib import Path

import nbformat
import pytest

# Subprocesses, whole figure sets or command runs: outside the developer loop.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
_spec = importlib.util.spec_from_file_location("make_notebooks", ROOT / "tools" / "make_notebooks.py")
make_notebooks = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_notebooks)


def _figure_cells(nb):
    return [c for c in nb.cells if "figure" in c.metadata.get("tags", [])]


def _check_outputs(nb):
    code = [c for c in nb.cells if c.cell_type == "code"]
    errors = [o for c in code for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors, errors[0]
    figure_cells = _figure_cells(nb)
    assert figure_cells
    for c in figure_cells:
        pngs = [o for o in c.outputs if o.output_type in ("display_data", "execute_result") and "image/png" in o.data]
        assert len(pngs) == 1, (c.source, [o.get("data", {}).keys() for o in c.outputs])
    for c in nb.cells:
        if "animation" in c.metadata.get("tags", []):
            assert any("image/gif" in o.get("data", {}) for o in c.outputs), c.source
    # No figure shown only as its text repr ("<Figure size ... with 8 Axes>").
    texts = [o.data["text/plain"] for c in code for o in c.outputs if o.output_type == "execute_result"
             and "image/png" not in o.data and "text/plain" in o.data]
    assert not any("<Figure size" in t for t in texts), texts


def test_there_are_notebooks():
    assert [p.name for p in NOTEBOOKS] == sorted(make_notebooks.sources())


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_notebook_matches_generator(path):
    """Cheap (no execution): same cells as tools/make_notebooks.py, executed top to bottom in one
    kernel (execution counts 1..n), every figure cell shows its PNG; sizes stay modest."""
    nb = nbformat.read(path, as_version=4)
    want = make_notebooks.build(path.name)
    assert [(c.cell_type, c.source, c.metadata.get("tags", [])) for c in nb.cells] == \
        [(c.cell_type, c.source, c.metadata.get("tags", [])) for c in want.cells], \
        f"{path.name} is stale: run tools/make_notebooks.py {path.name}"
    counts = [c.execution_count for c in nb.cells if c.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1)), counts
    _check_outputs(nb)
    assert sum(c.cell_type == "markdown" for c in nb.cells) >= 2
    assert path.stat().st_size < 1_500_000


def test_figure_cells_are_tagged():
    """A cell that plots (jaxik.plot or pyplot) is tagged, so its PNG is checked."""
    for name, cells in make_notebooks.sources().items():
        for c in cells:
            if c.cell_type == "code" and ("plot." in c.source or "plt." in c.source) and "import" not in c.source:
                assert {"figure", "animation"} & set(c.metadata.get("tags", [])), (name, c.source)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path, tmp_path):
    """The generator's cells execute without error and every figure cell displays a PNG; the
    notebook writes nothing into its working folder (its files go to temporary folders)."""
    nb = make_notebooks.execute(make_notebooks.build(path.name), timeout=300, cwd=tmp_path)
    _check_outputs(nb)
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "written into the notebook's folder"
