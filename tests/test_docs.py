"""The documentation: the site builds in strict mode (its worked examples run during the build,
so a broken example fails it), every public name has its entry in the API reference, and the
example notebook runs from top to bottom and is the tour page's code.

Outside CI a missing tool (MkDocs and its plugins, nbclient) skips with its reason; in CI
(``CI=true``) it fails instead.  `.ci/run` builds the site once, in its own step, and these
tests check that build (``BUMPYLINE_CI_SITE``); run any other way, they build it themselves.
"""

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
NOTEBOOK = ROOT / "examples" / "tour.ipynb"
TOUR = ROOT / "docs" / "tour.md"


def need(module: str, why: str):
    """Import `module`, or skip (fail in CI) saying what is missing."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        msg = f"{why} needs {module} ({exc}); pip install '.[test]'"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["NO_MKDOCS_2_WARNING"] = "1"
    env["MPLBACKEND"] = "Agg"
    return env


#: Set by .ci/run to the site its documentation step built (``mkdocs build --strict``, with
#: this module's `_env`) from this checkout just before the tests: the tests check that build
#: instead of making a second one.  Unset (any other run), the site is built here.
CI_SITE = "BUMPYLINE_CI_SITE"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    for m in ("mkdocs", "material", "mkdocstrings_handlers.python", "markdown_exec"):
        need(m, "the documentation site")
    if os.environ.get(CI_SITE):
        built = Path(os.environ[CI_SITE])
        assert (built / "index.html").is_file(), f"{CI_SITE}={built} holds no built site"
        return built
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(out)], cwd=ROOT, env=_env(), capture_output=True, text=True)
    assert proc.returncode == 0, ("mkdocs build --strict failed:\n" + proc.stdout[-4000:]
                                  + proc.stderr[-8000:])
    return out


def test_site_builds_strictly_with_its_examples_run(site):
    tour = (site / "tour" / "index.html").read_text()
    # the tour's blocks ran: their printed output and their figures are on the page
    assert "regime B" in tour and "sin theta_AB" in tour
    assert tour.count("data:image/png;base64,") >= 3
    run = (site / "guide" / "run" / "index.html").read_text()
    assert "mean velocity" in run and "Got 1.3 instead" in run      # `bumpyline run` executed
    for page in ("run", "theory", "sweep", "export", "phase", "reproduce", "figure", "animate"):
        html = (site / "guide" / page / "index.html").read_text()
        assert f"usage: bumpyline {page}" in html                     # its --help, generated


def test_every_public_name_is_in_the_api_reference(site):
    """The hook warns (so strict fails) when a name is missing; this checks the pages exist and
    hold each name's anchor, independently of the hook."""
    import pkgutil

    sys.path.insert(0, str(SRC))
    try:
        import bumpyline
    finally:
        sys.path.remove(str(SRC))
    modules = ["bumpyline"] + [m.name for m in pkgutil.walk_packages(bumpyline.__path__,
                                                                      "bumpyline.")
                               if not any(p.startswith("_") for p in m.name.split("."))]
    assert {"bumpyline.engine", "bumpyline.scenario", "bumpyline.sweep"} <= set(modules)
    for name in modules:
        page_module = "bumpyline.figures" if name.startswith("bumpyline.figures.") else name
        html = (site / "api" / page_module / "index.html").read_text()
        for member in getattr(importlib.import_module(name), "__all__", []):
            assert f'id="{name}.{member}"' in html, f"{name}.{member} not in the API reference"


def _tour_blocks() -> list[str]:
    """The visible Python blocks of the tour page, without the lines hidden from readers."""
    blocks = re.findall(r'```python ([^\n]*)\n(.*?)```', TOUR.read_text(), re.S)
    return ["\n".join(ln for ln in code.rstrip("\n").split("\n")
                      if "markdown-exec: hide" not in ln)
            for attrs, code in blocks if "source=" in attrs]


def test_the_notebook_is_the_tour_page():
    nbformat = need("nbformat", "the example notebook")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    cells = [c.source.rstrip("\n") for c in nb.cells if c.cell_type == "code"]
    assert cells == _tour_blocks()
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "commit the notebook without outputs"


def test_the_notebook_runs(tmp_path, monkeypatch):
    nbformat = need("nbformat", "the example notebook")
    nbclient = need("nbclient", "the example notebook")
    need("ipykernel", "the example notebook")
    for k, v in _env().items():                   # the kernel runs this checkout's sources
        monkeypatch.setenv(k, v)
    monkeypatch.delenv("MPLBACKEND")             # the notebook's own (inline) backend
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()                             # raises CellExecutionError on any error
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "regime B" in text and "sin theta_AB" in text
    pngs = [o for o in outputs if o.output_type in ("display_data", "execute_result")
            and "image/png" in o.get("data", {})]
    assert len(pngs) >= 3                         # the three figures show inline


def _headings(path: Path) -> set[str]:
    """A page's section titles: its headings, and the bold lead-ins of its paragraphs."""
    lines = path.read_text().splitlines()
    out = {re.sub(r"^#+\s*", "", line).strip() for line in lines if line.startswith("#")}
    out |= {m.group(1).rstrip(".") for line in lines if (m := re.match(r"\*\*([^*]+)\*\*", line))}
    return out


def test_every_docs_section_the_code_points_to_exists():
    # the code points users to `docs/<page>.md, "<section>"`; a renamed or missing section
    # leaves them at a dead end (the section's title may be longer than the reference)
    refs = set()
    for f in sorted(SRC.rglob("*.py")):
        text = f.read_text()
        for m in re.finditer(r'(docs/[\w/]+\.md),\s+\\?"([^"\\]+)\\?"', text):
            refs.add((m.group(1), re.sub(r"\s+#?\s*", " ", m.group(2)).strip(), f.name))
    assert len(refs) > 20  # the pattern finds the references
    dead = []
    for page, section, where in sorted(refs):
        doc = ROOT / page
        if not doc.exists():
            dead.append(f"{where}: {page} does not exist")
        elif not any(h.startswith(section) for h in _headings(doc)):
            dead.append(f"{where}: {page} has no section {section!r}")
    assert not dead, "\n".join(dead)
