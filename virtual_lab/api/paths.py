"""Files named by the Python API: the working directory first, then the source checkout, so
that ``"rigs/tti-1966.toml"`` and ``"protocols/tti_1966_repetitive.protocol"`` (the shipped
files) are found from a notebook in any directory."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

from ..errors import InputError

#: the source checkout that holds ``rigs/`` and ``protocols/`` next to the package
PROJECT_ROOT = Path(__file__).resolve().parents[2]


def resolve(path: str | os.PathLike) -> Path:
    """``path`` if it exists or is absolute, else the shipped file of that relative name if
    there is one, else ``path`` unchanged (the reader then says it is missing)."""
    given = Path(path)
    if given.exists() or given.is_absolute():
        return given
    shipped = PROJECT_ROOT / given
    return shipped if shipped.exists() else given


@contextmanager
def api_names():
    """Re-raise an InputError about a command-line option (``--out``, ``PROTOCOL``) as one
    about the API's parameter (``out``, ``protocol``); protocol-file errors keep their place."""
    try:
        yield
    except InputError as exc:
        field = exc.field
        if isinstance(field, str) and (field.startswith("--") or field.isupper()):
            raise InputError(field.lstrip("-").lower().replace("-", "_"), exc.value, exc.allowed) from None
        raise
