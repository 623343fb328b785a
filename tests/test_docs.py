"""The README's and the documentation's Python blocks run as written; the API pages name
public objects; relative links point at files that exist."""

import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import pytest

import jaxik

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))
_BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
_LINK = re.compile(r"\]\(([^)\s]+)\)")


def python_blocks(path: Path) -> list:
    return _BLOCK.findall(path.read_text())


#: The pages with Python blocks, as (name relative to the repository, the blocks in order).
CODE_PAGES = [(str(p.relative_to(ROOT)), "\n".join(blocks)) for p in PAGES if (blocks := python_blocks(p))]


def test_there_are_pages_with_python_blocks():
    assert len(CODE_PAGES) >= 8 and any(name == "README.md" for name, _ in CODE_PAGES)


@pytest.mark.slow
@pytest.mark.parametrize("name,code", CODE_PAGES, ids=[name for name, _ in CODE_PAGES])
def test_python_blocks_run_as_written(name, code, tmp_path, monkeypatch):
    """A page's Python blocks, in order, in one fresh namespace and an empty working folder.

    In the test process (the pages only ever switch float64 on, which the tests have on too),
    so that a page reuses the kernels the tests compiled instead of tracing them again."""
    import matplotlib
    import matplotlib.pyplot as plt

    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
    try:
        exec(compile(code, name, "exec"), {"__name__": "__main__"})
    finally:
        plt.close("all")
    assert jax.config.jax_enable_x64, f"{name} switched float64 off"


def test_api_pages_name_public_objects():
    """Each ``::: jaxik.name`` of the API pages is a public name of jaxik (or a submodule), and
    every public name appears on some API page (directly, or in a submodule's page)."""
    named = set()
    for page in (ROOT / "docs" / "api").glob("*.md"):
        named |= set(re.findall(r"^::: jaxik\.(\w+)$", page.read_text(), re.M))
    assert named, "no API pages"
    assert named <= set(jaxik.__all__), sorted(named - set(jaxik.__all__))
    modules = [getattr(jaxik, n) for n in named if n in ("design", "plot")]
    covered = named | {n for n in jaxik.__all__ if any(n in getattr(m, "__all__", ()) for m in modules)}
    assert set(jaxik.__all__) <= covered, sorted(set(jaxik.__all__) - covered)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_exist(page):
    for target in _LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#")[0]).resolve()
        assert path.exists(), f"{page.name}: broken link {target}"


@pytest.mark.slow
def test_site_builds_strict(tmp_path):
    """``mkdocs build --strict``: a broken link, a missing page or an unresolvable API reference fails."""
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                         capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-6000:]
    assert (tmp_path / "site" / "index.html").is_file()
