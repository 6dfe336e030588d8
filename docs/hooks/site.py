"""MkDocs hooks of bumpyline's site: the API reference and the environment of the worked examples.

- **API reference.**  One page per public module of bumpyline (every module whose dotted name
  has no part starting with an underscore; the figure modules share one page), generated at
  build time, with mkdocstrings rendering every name of the module's ``__all__`` (or, without
  ``__all__``, every public name it defines).  After rendering, each page is checked: a name of
  ``__all__`` without its entry on the page is a warning, hence an error under ``--strict``.
- **Worked examples.**  The examples run while the site is built (markdown-exec).  They must
  run this checkout's code: ``src/`` goes first on ``sys.path`` and ``PYTHONPATH``, and a
  ``bumpyline`` command that runs this interpreter on those sources goes first on ``PATH``.
  Shell examples work in a scratch folder, ``$BUMPYLINE_DOCS_WORK`` (removed after the
  build), so a build writes nothing into the checkout.  matplotlib draws with Agg.
"""

from __future__ import annotations

import importlib
import logging
import os
import pkgutil
import shutil
import stat
import sys
import tempfile
from pathlib import Path

from mkdocs.structure.files import File

log = logging.getLogger("mkdocs.hooks.bumpyline")

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
FIGURES = "bumpyline.figures"

_pages: dict[str, tuple[str, list[tuple[str, list[str]]]]] = {}   # src_uri -> (title, checks)
_work: list[str] = []


def public_modules() -> list[str]:
    """Dotted names of bumpyline's public modules, the package first."""
    import bumpyline

    names = ["bumpyline"]
    for info in pkgutil.walk_packages(bumpyline.__path__, "bumpyline."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


def exported(module_name: str) -> list[str] | None:
    """The module's ``__all__`` (None when it has none)."""
    mod = importlib.import_module(module_name)
    names = getattr(mod, "__all__", None)
    return None if names is None else [str(n) for n in names]


def _block(name: str, members: list[str] | None, root_heading: bool, level: int) -> str:
    lines = [f"::: {name}", "    options:", f"      show_root_heading: {str(root_heading).lower()}",
             f"      heading_level: {level}"]
    if members is not None:
        lines.append("      filters: []")
        lines.append("      members:")
        lines += [f"        - {m}" for m in members]
    return "\n".join(lines) + "\n"


def _environment(config) -> None:
    work = tempfile.mkdtemp(prefix="bumpyline-docs-")
    _work.append(work)
    bindir = Path(work) / "bin"
    bindir.mkdir()
    shim = bindir / "bumpyline"
    shim.write_text("#!/bin/sh\n"
                    f'exec "{sys.executable}" -c "import sys; from bumpyline.cli import main; '
                    'sys.exit(main())" "$@"\n')
    shim.chmod(shim.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    os.environ["PATH"] = f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = str(SRC) + (os.pathsep + old if old else "")
    os.environ["BUMPYLINE_DOCS_WORK"] = work
    os.environ["MPLBACKEND"] = "Agg"
    os.environ.setdefault("COLUMNS", "96")          # argparse's --help width
    if str(SRC) not in sys.path:
        sys.path.insert(0, str(SRC))


def on_config(config):
    _environment(config)
    _pages.clear()
    modules = public_modules()
    figure_modules = [m for m in modules if m.startswith(FIGURES + ".")]
    nav = []
    for name in modules:
        if name in figure_modules:
            continue
        uri = f"api/{name}.md"
        members = exported(name)
        text = f"# {name}\n\n" + _block(name, members, False, 2)
        checks = [(name, members or [])]
        if name == FIGURES:
            text += ("\n## The figure modules\n\nOne module per figure of the paper, and the "
                     "two studies beyond it.\n\n")
            for sub in figure_modules:
                sub_members = exported(sub)
                text += "\n" + _block(sub, sub_members, True, 3)
                checks.append((sub, sub_members or []))
        _pages[uri] = (text, checks)
        nav.append({name: uri})
    config["nav"] = list(config["nav"] or []) + [{"API reference": nav}]
    return config


def on_files(files, config):
    for uri, (text, _) in _pages.items():
        files.append(File.generated(config, uri, content=text))
    return files


def on_page_content(html, page, config, files):
    entry = _pages.get(page.file.src_uri)
    if entry is None:
        return html
    for module, members in entry[1]:
        for m in members:
            if f'id="{module}.{m}"' not in html:
                log.warning("API reference: %s.%s (in __all__) is not documented on %s",
                            module, m, page.file.src_uri)
    return html


def on_shutdown():
    while _work:
        shutil.rmtree(_work.pop(), ignore_errors=True)
