"""Where kr6gen finds its templates and writes by default.

The templates live in the repository's templates/; the package reaches them
through kr6gen/_templates, a symbolic link that a wheel turns into files, so an
editable install and a plain `pip install` read the same templates (a checkout
without symbolic links reads templates/ directly).  Default
output folders are the repository's (generated/, docs/report/) when kr6gen
runs from a checkout, else folders of the same names in the working directory.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
REPO = PACKAGE.parent
IN_CHECKOUT = (REPO / "pyproject.toml").is_file() and (REPO / "templates").is_dir()
# where git checks links out as plain files (Windows, core.symlinks false), the
# checkout's own templates/
TEMPLATE_DIR = (PACKAGE / "_templates" if (PACKAGE / "_templates").is_dir()
                else REPO / "templates")


def default_dir(relative: str) -> Path:
    """REPO/relative in a checkout, else ./<last part of relative>."""
    return REPO / relative if IN_CHECKOUT else Path.cwd() / Path(relative).name


def shown(path) -> str:
    """A path as a page quotes its command: relative to the repository (POSIX
    separators) when it lies inside the checkout, else as given."""
    try:
        return Path(path).resolve().relative_to(REPO).as_posix()
    except ValueError:
        return str(path)
