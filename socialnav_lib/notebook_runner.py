"""Run a py:percent notebook with papermill after validating its parameters.

Notebooks (``notebooks/NN_verb_noun.py``) keep their parameters in one cell tagged
``parameters`` (``# %% tags=["parameters"]``), one typed literal per line with a trailing comment::

    profile = "default"  # a name of experiments.profiles.PROFILE_NAMES
    seed = 0  # root seed, int >= 0
    force = False  # True: recompute artefacts even when cached

:func:`run_notebook` checks the given parameters against that cell and their ranges (unknown name,
wrong type or a value outside :data:`PARAMETER_RANGES`: ``ValueError``) before a kernel starts,
executes the notebook with papermill in a kernel of *this* interpreter, and keeps
the executed copy. The kernel is started as ``sys.executable -m ipykernel_launcher`` with this
package's root on ``PYTHONPATH``, so no Jupyter kernelspec needs to be installed (only
``ipykernel`` importable in the interpreter) and the kernel imports the same ``socialnav_lib``.

CLI: ``python -m socialnav_lib.notebook_runner NOTEBOOK.py OUT.ipynb -p name value ...``.
"""

from __future__ import annotations

import argparse
import ast
import io
import os
import re
import sys
import tempfile
import tokenize
from collections.abc import Callable
from pathlib import Path, PurePath
from typing import Any

import jupytext
import nbformat
import numpy as np
import papermill
import traitlets
import zmq
from jupyter_client.kernelspec import KernelSpec
from jupyter_client.manager import KernelManager
from papermill.exceptions import PapermillExecutionError

from socialnav_lib.core.layout import REPOSITORY as ROOT

#: Tags papermill adds to cells that are not part of the source notebook.
_ADDED_TAGS = {"injected-parameters", "papermill-error-cell-tag"}
#: Number of source lines of a failing cell quoted in a NotebookError.
_SOURCE_LINES = 5
#: Least seconds between two redraws of a progress bar in the kernel (``TQDM_MININTERVAL``).
BAR_SECONDS = 3


class NotebookError(RuntimeError):
    """A notebook cell raised. Names the notebook, the cell and the exception.

    Attributes: ``notebook`` (the .py path), ``cell`` (1-based index among the notebook's own
    cells, as they appear in the .py file), ``source`` (the cell's source), ``exception``
    (``"Name: message"``), ``executed`` (path of the kept executed copy, or None).
    """

    def __init__(
        self, notebook: Path, cell: int | None, source: str, exception: str, executed: Path | None
    ):
        self.notebook, self.cell, self.source = notebook, cell, source
        self.exception, self.executed = exception, executed
        head = "\n".join("    " + line for line in source.splitlines()[:_SOURCE_LINES])
        where = f"cell {cell}" if cell is not None else "an unknown cell"
        kept = f"\nexecuted copy kept at {executed}" if executed is not None else ""
        super().__init__(f"notebook {notebook}: {where} failed:\n{head}\n{exception}{kept}")


class _ThisInterpreterKernelManager(KernelManager):
    """Kernel manager that always launches ``sys.executable -m ipykernel_launcher``.

    Bypasses the kernelspec lookup, so the kernel runs in the caller's interpreter (virtualenv)
    whatever kernelspecs are installed, with the package root prepended to ``PYTHONPATH``.
    The local TCP channels are CurveZMQ-encrypted where pyzmq supports it (as Jupyter does).
    """

    @traitlets.default("transport_encryption")
    def _default_transport_encryption(self) -> str:
        return "auto" if zmq.has("curve") else "disabled"

    @property
    def kernel_spec(self) -> KernelSpec:
        python_path = os.environ.get("PYTHONPATH", "")
        return KernelSpec(
            argv=[sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
            display_name=f"Python ({sys.executable})",
            language="python",
            metadata={"supported_encryption": ["curve"]},  # as ipykernel's own kernelspec
            env={
                "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), python_path) if p),
                # text bars redrawn at most every few seconds: a few lines a minute in the
                # executed copy and on the terminal (tqdm reads TQDM_* as its defaults)
                "TQDM_MININTERVAL": os.environ.get("TQDM_MININTERVAL", str(BAR_SECONDS)),
            },
        )


def _parameters_source(path_py: Path, nb: nbformat.NotebookNode) -> str:
    """Source of the (single) cell tagged ``parameters``; ValueError if none or several."""
    cells = [c for c in nb.cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    if len(cells) != 1:
        raise ValueError(
            f"notebook {path_py}: expected exactly one cell tagged 'parameters' "
            f'(# %% tags=["parameters"]), found {len(cells)}'
        )
    return cells[0].source


def notebook_parameters(path_py: str | Path) -> dict[str, tuple[Any, type, str]]:
    """The parameters of a py:percent notebook: ``{name: (default, type, comment)}``.

    Parsed with :mod:`ast` from the cell tagged ``parameters``: every statement must be
    ``name = literal`` (or ``name: annotation = literal``) with an optional trailing comment. The
    type is that of the default (``type(None)`` for a None default, which accepts any value).
    """
    path_py = Path(path_py)
    source = _parameters_source(path_py, jupytext.read(path_py))
    try:
        tree = ast.parse(source)
        tokens = tokenize.generate_tokens(io.StringIO(source).readline)
        comments = {
            t.start[0]: t.string.lstrip("#").strip() for t in tokens if t.type == tokenize.COMMENT
        }
    except (SyntaxError, tokenize.TokenError) as exc:
        raise ValueError(f"notebook {path_py}: parameters cell does not parse: {exc}") from exc
    out: dict[str, tuple[Any, type, str]] = {}
    for stmt in tree.body:
        target = stmt.targets[0] if isinstance(stmt, ast.Assign) else getattr(stmt, "target", None)
        value = getattr(stmt, "value", None)
        if (
            not isinstance(stmt, (ast.Assign, ast.AnnAssign))
            or (isinstance(stmt, ast.Assign) and len(stmt.targets) != 1)
            or not isinstance(target, ast.Name)
            or value is None
        ):
            raise ValueError(
                f"notebook {path_py}: parameters cell line {stmt.lineno}: expected "
                f"'name = literal  # comment', got {ast.get_source_segment(source, stmt)!r}"
            )
        try:
            default = ast.literal_eval(value)
        except ValueError as exc:
            raise ValueError(
                f"notebook {path_py}: parameter {target.id!r} (line {stmt.lineno}) must be a "
                f"literal, got {ast.get_source_segment(source, value)!r}"
            ) from exc
        comment = comments.get(stmt.end_lineno, comments.get(stmt.lineno, ""))
        out[target.id] = (default, type(default), comment)
    return out


PARAMETER_RANGES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "seed": (lambda v: v >= 0, "an integer >= 0"),
    "force_since": (lambda v: v >= 0, "a Unix time >= 0 (0: none)"),
    "n_peds": (lambda v: 4 <= v <= 7, "4..7 pedestrians"),
    "duration": (lambda v: v > 0, "seconds > 0"),
    "robot_speed": (lambda v: v >= 0, "a speed >= 0 m/s"),
    "shown_run": (lambda v: v >= 0, "a run >= 0"),
    "shown_n_peds": (lambda v: v >= 1, "at least 1 pedestrian"),
}
"""The allowed values of the notebooks' parameters, by name (a name means the same in every
notebook): (test, what is expected). ``profile`` must name a profile (``profiles``)."""


def check_range(name: str, value: Any) -> None:
    """ValueError naming the parameter when ``value`` is outside its range
    (:data:`PARAMETER_RANGES`, ``profile`` among ``profiles.PROFILE_NAMES``)."""
    if name == "profile":
        from socialnav_lib.experiments.profiles import (
            PROFILE_NAMES,  # imports torch: only when needed
        )

        if value not in PROFILE_NAMES:
            raise ValueError(
                f"parameter 'profile': expected one of {', '.join(PROFILE_NAMES)}, got {value!r}"
            )
    elif name in PARAMETER_RANGES:
        test, expected = PARAMETER_RANGES[name]
        if not test(value):
            raise ValueError(f"parameter {name!r}: expected {expected}, got {value!r}")


def validate_parameters(path_py: str | Path, parameters: dict[str, Any]) -> dict[str, Any]:
    """Check ``parameters`` against the notebook's parameters cell and their ranges
    (:func:`check_range`); return them converted for injection (int -> float for a float
    parameter, numpy scalar -> Python scalar, path -> str for a str parameter). ValueError names
    the notebook and the parameter."""
    known = notebook_parameters(path_py)
    out = {}
    for name, value in parameters.items():
        if name not in known:
            raise ValueError(
                f"notebook {path_py}: unknown parameter {name!r}; known parameters: "
                + ", ".join(sorted(known))
            )
        _, expected, _ = known[name]
        if isinstance(value, np.generic):  # numpy scalar -> Python scalar
            value = value.item()
        if isinstance(value, PurePath) and expected is str:
            value = str(value)
        if expected is float and type(value) is int:
            value = float(value)
        if expected is not type(None) and type(value) is not expected:
            raise ValueError(
                f"notebook {path_py}: parameter {name!r} expects {expected.__name__}, "
                f"got {type(value).__name__} ({value!r})"
            )
        try:
            check_range(name, value)
        except ValueError as exc:
            raise ValueError(f"notebook {path_py}: {exc}") from None
        out[name] = value
    return out


def _failing_cell(executed: Path) -> tuple[int | None, str]:
    """(1-based index among the source notebook's cells, source) of the first failing cell."""
    nb = nbformat.read(executed, as_version=4)
    own = [c for c in nb.cells if not _ADDED_TAGS & set(c.get("metadata", {}).get("tags", []))]
    for i, cell in enumerate(own, start=1):
        errored = any(o.get("output_type") == "error" for o in cell.get("outputs", []))
        if errored or cell.get("metadata", {}).get("papermill", {}).get("exception"):
            return i, cell.source
    return None, ""


_BAR = re.compile(r"\r|\|\s*[\d.]+[kM]?/[\d.?]+[kM]? \[")
"""A line of a text progress bar (tqdm redraws with a carriage return; a bar's ``n/total [``)."""


def _without_bars(text: str) -> str:
    """``text`` (a cell's stderr) without the lines of text progress bars."""
    return "".join(line for line in text.splitlines(keepends=True) if not _BAR.search(line))


def _set_paths(executed: Path, path_py: Path, out_ipynb: Path) -> None:
    """Record the real input (.py) and output paths in the executed copy's metadata, and leave
    the progress bars out of its cells' stderr (they were shown on the terminal when streamed):
    the executed notebook keeps what the cells printed, warnings and errors."""
    nb = nbformat.read(executed, as_version=4)
    for cell in nb.cells:
        outputs = []
        for o in cell.get("outputs", []):
            if o.get("output_type") == "stream" and o.get("name") == "stderr":
                o["text"] = _without_bars(o.get("text", ""))
                if not o["text"]:
                    continue
            outputs.append(o)
        if cell.cell_type == "code":
            cell.outputs = outputs
    nb.metadata.setdefault("papermill", {})
    nb.metadata.papermill["input_path"] = str(path_py)
    nb.metadata.papermill["output_path"] = str(out_ipynb)
    nbformat.write(nb, executed)


def check_pairing(path_py: Path) -> None:
    """ValueError when the ``.ipynb`` paired with ``path_py`` (beside it, same stem) is newer than
    it: the runner executes the ``.py``, so an edit saved only to the ``.ipynb`` would be ignored."""
    paired = path_py.with_suffix(".ipynb")
    if paired.is_file() and paired.stat().st_mtime > path_py.stat().st_mtime:
        raise ValueError(
            f"{paired} is newer than {path_py}, which is what runs: save the pair with jupytext "
            f"(jupytext --sync {paired}) or delete {paired}"
        )


def run_notebook(
    path_py: str | Path,
    out_ipynb: str | Path,
    parameters: dict[str, Any] | None = None,
    *,
    cwd: str | Path | None = None,
    progress: bool = True,
    stream: bool = False,
) -> Path:
    """Execute the py:percent notebook ``path_py`` with ``parameters``; keep it at ``out_ipynb``.

    Parameters are validated first (:func:`validate_parameters`). The kernel runs in ``cwd``
    (default: the caller's working directory). ``progress``: papermill's bar over the cells;
    ``stream``: the cells' printed output and progress bars are also written to this process's
    stdout and stderr as they come (what the pipeline shows on its terminal). The executed copy is written to a temporary
    file and renamed to ``out_ipynb`` only on success, so ``out_ipynb`` is never half written.
    On a failing cell, the executed copy is kept at ``<out stem>.failed.ipynb`` (an earlier
    ``out_ipynb`` is left as it was) and :class:`NotebookError` is raised. Returns ``out_ipynb``.
    """
    path_py, out_ipynb = Path(path_py), Path(out_ipynb)
    if not path_py.is_file():
        raise FileNotFoundError(f"notebook {path_py} does not exist")
    check_pairing(path_py)
    params = validate_parameters(path_py, parameters or {})
    nb = jupytext.read(path_py)
    out_ipynb.parent.mkdir(parents=True, exist_ok=True)
    failed = out_ipynb.with_name(out_ipynb.stem + ".failed.ipynb")
    with tempfile.TemporaryDirectory(dir=out_ipynb.parent, prefix=".run-") as tmp:
        src, dst = Path(tmp) / f"{path_py.stem}.ipynb", Path(tmp) / out_ipynb.name
        nbformat.write(nb, src)
        try:
            papermill.execute_notebook(
                str(src),
                str(dst),
                parameters=params,
                kernel_name="python3",
                language="python",
                cwd=None if cwd is None else str(cwd),
                progress_bar=progress,
                kernel_manager_class=_ThisInterpreterKernelManager,
                stdout_file=sys.stdout if stream else None,
                stderr_file=sys.stderr if stream else None,
            )
        except Exception as exc:
            if not dst.is_file():  # failed before anything was executed (e.g. kernel start)
                raise NotebookError(
                    path_py, None, "", f"{type(exc).__name__}: {exc}", None
                ) from exc
            cell, source = _failing_cell(dst)
            if isinstance(exc, PapermillExecutionError):
                last = f"{exc.ename}: {exc.evalue}"
            else:
                lines = str(exc).strip().splitlines() or [""]
                last = f"{type(exc).__name__}: {lines[-1]}"
            _set_paths(dst, path_py, failed)
            os.replace(dst, failed)
            raise NotebookError(path_py, cell, source, last, failed) from exc
        _set_paths(dst, path_py, out_ipynb)
        os.replace(dst, out_ipynb)
        failed.unlink(missing_ok=True)  # a failed copy from an earlier try is now stale
    return out_ipynb


def _literal(text: str) -> Any:
    """A CLI value as a Python literal (``3``, ``0.5``, ``True``, ``[1, 2]``), else the string."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; see the module docstring."""
    parser = argparse.ArgumentParser(
        prog="python -m socialnav_lib.notebook_runner", description=__doc__.splitlines()[0]
    )
    parser.add_argument("notebook", type=Path, help="py:percent notebook")
    parser.add_argument("out", type=Path, nargs="?", help="executed copy (.ipynb)")
    parser.add_argument(
        "-p",
        "--parameter",
        nargs=2,
        action="append",
        default=[],
        metavar=("NAME", "VALUE"),
        help="set one parameter of the notebook's parameters cell (repeatable; --list shows them)",
    )
    parser.add_argument(
        "--cwd", type=Path, default=None, help="kernel working directory (default: this one)"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--list", action="store_true", help="list the notebook's parameters")
    parser.epilog = "Exit status: 0 done; 1 the notebook failed; 2 a bad argument (one line)."
    args = parser.parse_args(argv)
    try:
        if not args.notebook.is_file():
            raise ValueError(f"{args.notebook}: notebook not found")
        if args.out is not None and args.out.is_dir():
            raise ValueError(f"{args.out}: a folder; name the executed copy's file (.ipynb)")
        if args.list or args.out is None:
            for name, (default, kind, comment) in notebook_parameters(args.notebook).items():
                print(f"{name}: {kind.__name__} = {default!r}  # {comment}")
            return 0
        params = {name: _literal(value) for name, value in args.parameter}
        validate_parameters(args.notebook, params)
    except ValueError as exc:  # bad input, found before the kernel starts
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        out = run_notebook(
            args.notebook, args.out, params, cwd=args.cwd, progress=not args.no_progress
        )
    except (ValueError, NotebookError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
