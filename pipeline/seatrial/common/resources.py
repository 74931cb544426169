"""Where seatrial's data folders are: ``sql/`` and ``schemas/``.

They are package data, inside the package folder (``pipeline/seatrial/sql``,
``pipeline/seatrial/schemas`` in a checkout; ``seatrial/sql``, ``seatrial/schemas`` in an
installed wheel). Every module finds them here, so ``seatrial`` works from any working
directory and on Dask workers that have only the wheel.

It also imports the optional dependencies (the extras of pyproject.toml: ``dask``
for ``--executor dask``, ``charts`` for ``seatrial charts``) for the few places that
need them, with an error that says which extra to install.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from types import ModuleType

from seatrial.common.errors import SeatrialError

__all__ = ["ARCHIVE_FORMATS", "COLUMNS_TOML", "FORMATS_DIR", "MissingExtraError", "PACKAGE_DIR", "SCHEMAS_DIR",
           "SQL_DIR", "data_dir", "find_format", "format_folders", "format_search_path", "import_extra"]

#: the ``seatrial`` package folder (this file is ``seatrial/common/resources.py``)
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def data_dir(name: str) -> Path:
    """The package data folder ``name`` (``"sql"`` or ``"schemas"``)."""
    candidate = PACKAGE_DIR / name
    if candidate.is_dir():
        return candidate
    raise FileNotFoundError(f"seatrial's data folder '{name}' is not in {PACKAGE_DIR}: reinstall seatrial")


SQL_DIR = data_dir("sql")
SCHEMAS_DIR = data_dir("schemas")
FORMATS_DIR = SCHEMAS_DIR / "formats"
COLUMNS_TOML = SCHEMAS_DIR / "columns.toml"


class MissingExtraError(SeatrialError, ImportError):
    """An optional dependency is not installed; the message names the pip command."""


def import_extra(module: str, extra: str, needed_for: str) -> ModuleType:
    """Import ``module`` of the optional dependency group ``extra`` (pyproject.toml
    ``[project.optional-dependencies]``), or raise MissingExtraError naming
    ``pip install 'seatrial[extra]'`` and what needs it (``needed_for``)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f"{needed_for} needs {module.split('.')[0]}, which is not installed ({exc}): "
            f"pip install 'seatrial[{extra}]'") from exc


#: the folder of format files inside an archive (``ARCHIVE/formats/NAME.toml``): a user of the
#: installed wheel adds a logger there (or in ``seatrial run --formats DIR``) without writing
#: into site-packages; it is no vessel folder (unless it holds a vessel.toml)
ARCHIVE_FORMATS = "formats"


def format_search_path(archive: Path | None = None, extra: Path | None = None) -> list[Path]:
    """The folders a format name is looked up in, first match wins: ``extra`` (``seatrial run
    --formats DIR``), then ``ARCHIVE/formats/`` (:data:`ARCHIVE_FORMATS`), then the built-in
    ``schemas/formats/``. Folders that do not exist are left out (the built-in one never is)."""
    dirs = [Path(extra)] if extra is not None else []
    if archive is not None:
        dirs.append(Path(archive) / ARCHIVE_FORMATS)
    return [d for d in dirs if d.is_dir()] + [FORMATS_DIR]


def format_folders(formats_dir) -> list[Path]:
    """``formats_dir`` as a list of folders: None (the built-in folder), a folder, a list of
    folders, or a string of folders joined by ``os.pathsep`` (like PATH: what a TrialJob carries)."""
    if formats_dir is None:
        return [FORMATS_DIR]
    if isinstance(formats_dir, (list, tuple)):
        return [Path(d) for d in formats_dir]
    return [Path(d) for d in str(formats_dir).split(os.pathsep) if d]


def find_format(name: str, formats_dir=None) -> Path | None:
    """The format file ``NAME.toml`` of the first folder of the search path ``formats_dir``
    (:func:`format_folders`) that holds it, or None."""
    for folder in format_folders(formats_dir):
        path = folder / f"{name}.toml"
        if path.is_file():
            return path
    return None
