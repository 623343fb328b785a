"""The notebooks: committed with outputs that match tools/make_notebooks.py, and executable,
with an image/png output for every figure cell."""

import ast
import base64
import contextlib
import importlib.util
import io
import linecache
from pathlib import Path

import jax
import nbformat
import pytest
from nbformat.v4 import new_output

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


def _run_in_process(nb, name):
    """Execute ``nb``'s code cells top to bottom in one fresh namespace of this process, and
    record each cell's outputs as a Jupyter kernel does: printed text, the value of a last
    expression through IPython's display formatter (``_repr_png_`` figures become image/png,
    ``IPython.display.Image`` GIFs image/gif), and the pyplot figures left open by the cell as
    PNGs, as the inline backend shows them. A failing cell raises, naming its cell."""
    import matplotlib
    import matplotlib.pyplot as plt
    from IPython.core.formatters import DisplayFormatter

    matplotlib.use("Agg")
    plt.close("all")
    formatter = DisplayFormatter()
    namespace = {"__name__": "__main__"}
    count = 0
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        count += 1
        filename = f"<{name} cell {count}>"
        linecache.cache[filename] = (len(cell.source), None, cell.source.splitlines(True), filename)
        tree = ast.parse(cell.source, filename)
        last = tree.body.pop() if tree.body and isinstance(tree.body[-1], ast.Expr) else None
        out, value = io.StringIO(), None
        with contextlib.redirect_stdout(out):  # plt.show() under Agg: nothing
            exec(compile(tree, filename, "exec"), namespace)
            if last is not None:
                value = eval(compile(ast.Expression(last.value), filename, "eval"), namespace)
        outputs = [new_output("stream", name="stdout", text=out.getvalue())] if out.getvalue() else []
        if value is not None:
            data, metadata = formatter.format(value)
            data = {k: base64.b64encode(v).decode() if isinstance(v, bytes) else v for k, v in data.items()}
            outputs.append(new_output("execute_result", data=data, metadata=metadata, execution_count=count))
        for number in plt.get_fignums():
            figure = plt.figure(number)
            buf = io.BytesIO()
            figure.savefig(buf, format="png", dpi=72)
            png = base64.b64encode(buf.getvalue()).decode()
            outputs.append(new_output("display_data", data={"image/png": png, "text/plain": repr(figure)}))
        plt.close("all")
        cell.outputs, cell.execution_count = outputs, count
    return nb


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path, tmp_path, monkeypatch):
    """The generator's cells execute without error and every figure cell displays a PNG; the
    notebook writes nothing into its working folder (its files go to temporary folders).

    In the test process, as the documentation pages' blocks are (the notebooks only ever switch
    float64 on, which the tests have on too), so that a notebook reuses the kernels compiled
    before it; the committed outputs, checked above, come from a Jupyter kernel."""
    monkeypatch.chdir(tmp_path)
    nb = _run_in_process(make_notebooks.build(path.name), path.name)
    _check_outputs(nb)
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "written into the notebook's folder"
    assert jax.config.jax_enable_x64, f"{path.name} switched float64 off"
