"""Keyword arguments checked by name, so a misspelt one is the package's own error listing the legal ones.

Python's own ``TypeError: got an unexpected keyword argument`` names neither the legal choices nor
a close match, and a ``**options`` pass-through would report it from deep inside.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from milp_opacity.errors import OpacityError


def check_keywords(where: str, given: Iterable[str], legal: Iterable[str], error: type[OpacityError]) -> None:
    """Raise ``error`` for the first keyword in ``given`` that is not in ``legal`` (with a "did you mean")."""
    allowed = list(legal)
    for key in given:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise error(f"{where}: unknown keyword {key!r}{hint}; legal keywords: {', '.join(allowed)}")
