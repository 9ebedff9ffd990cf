"""Run the book's notebooks as tests.

    python -m pytest tests chapters proofs --nbmake --overwrite

The chapters and proofs are Jupytext percent notebooks (``chapters/*.py``, ``proofs/*.py``).
nbmake only collects ``*.ipynb``, so with ``--nbmake`` this hook converts each one with
Jupytext into ``build/notebooks/<folder>/<name>.ipynb`` (an ignored folder; not ``_build``,
which nbmake skips) and hands that copy to nbmake's own collector. The test keeps the ``.py``
file's id (``chapters/01_kgrl_problem.py::01_kgrl_problem.py``), and a failure shows the
failing cell and its traceback as nbmake reports them.

* Budget: the notebooks read ``KGRL_BUDGET``; under pytest it defaults to ``smoke`` (seconds
  per notebook), where a reader running a chapter by hand gets ``tutorial``. Set
  ``KGRL_BUDGET=tutorial`` to test the reader's budget.
* ``--overwrite`` makes nbmake write the executed notebook back over the *converted copy*
  (never over a source); ``tests/test_book.py`` runs after the notebooks and then builds the
  book from those executed copies instead of running every notebook a second time. Without
  ``--overwrite`` the book test executes them itself.
* The kernel gets the repository root on ``PYTHONPATH``, so ``import kgrl_min`` works from
  ``build/notebooks/...`` without installing the package.
"""
from __future__ import annotations

import kgrl_min  # noqa: F401  (first of all: pins the numerics, kgrl_min.numerics)

import importlib.util
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent

os.environ.setdefault("KGRL_BUDGET", "smoke")


def _book_tools():
    spec = importlib.util.spec_from_file_location("kgrl_build_book", ROOT / "scripts" / "build_book.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_BOOK = _book_tools()


def pytest_configure(config):
    # kernels started by nbmake inherit this process's environment
    os.environ.update({k: v for k, v in _BOOK.kernel_env(_BOOK.budget_from_env("smoke")).items()
                       if k in ("KGRL_BUDGET", "PYTHONPATH")})


def pytest_collect_file(file_path: Path, parent):
    if not parent.config.getoption("nbmake", default=False):
        return None
    if file_path.parent.parent != ROOT or file_path.parent.name not in _BOOK.NOTEBOOK_DIRS:
        return None
    if not _BOOK.is_percent_notebook(file_path):
        return None
    from nbmake.pytest_items import NotebookFile, NotebookItem

    ipynb = _BOOK.convert(file_path, _BOOK.budget_from_env("smoke"))

    class JupytextNotebook(NotebookFile):
        """A ``.py`` notebook, run by nbmake from its converted ``.ipynb`` copy."""

        def collect(self):
            yield NotebookItem.from_parent(self, filename=str(ipynb))

    return JupytextNotebook.from_parent(parent, path=file_path)


class _NotAModule(pytest.File):
    """Stands in for a notebook given by name (``pytest chapters/01_x.py``): pytest would otherwise
    import it as a test module and so run the whole chapter a second time, in-process."""

    def collect(self):
        return []


def pytest_pycollect_makemodule(module_path: Path, parent):
    if module_path.parent.parent == ROOT and module_path.parent.name in _BOOK.NOTEBOOK_DIRS \
            and _BOOK.is_percent_notebook(module_path):
        return _NotAModule.from_parent(parent, path=module_path)
    return None


def _is_book_item(item) -> bool:
    path = Path(str(item.fspath))
    return path.name == "test_book.py" or (
        path.parent.parent == ROOT and path.parent.name in _BOOK.NOTEBOOK_DIRS)


def pytest_collection_modifyitems(session, config, items):
    """The book test last, so that it finds the notebooks nbmake has just executed.

    Under pytest-xdist (``-n 2 --dist loadgroup``, the README's test command) the notebooks
    and the book test form one group, which one worker runs in this order while the other
    workers share the unit tests."""
    items.sort(key=lambda item: Path(str(item.fspath)).name == "test_book.py")
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # the book's group is the longest chain of the run: hand it out first, so that
        # it runs beside the unit tests rather than after them
        items.sort(key=lambda item: not _is_book_item(item))
        for item in items:
            if _is_book_item(item):
                item.add_marker(pytest.mark.xdist_group("book"))
            elif _uses_module_fixture(item):
                # a module-scoped fixture is built once per worker that runs one of its
                # tests: the proof mutants' (about 300 s) would otherwise run twice
                item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def _uses_module_fixture(item) -> bool:
    """Whether ``item`` takes a fixture of module scope (its own module's, built once)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None or getattr(item, "module", None) is None:
        return False
    return any(defs[-1].scope == "module" and defs[-1].baseid.endswith(
        Path(str(item.fspath)).name) for defs in info.name2fixturedefs.values())
