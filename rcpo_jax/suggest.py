"""Did-you-mean hints for a name that is none of the known ones (envs, presets, fields,
algorithms, a choice on the command line)."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def _fold(text: str) -> str:
    return text.lower().replace("-", "").replace("_", "")


def nearest(text: str, names: Iterable, n: int = 3, cutoff: float = 0.6) -> list[str]:
    """The `names` a mistyped `text` most likely meant: those spelled the same up to case, `-` and
    `_` (`HalfCheetah` for `halfcheetah`, `ppolag` for `PPOLag`), else the nearest
    spellings (difflib's, on the folded names)."""
    names = [str(x) for x in names]
    same = [x for x in names if _fold(x) == _fold(text)]
    if same:
        return same
    folded = {_fold(x): x for x in names}
    close = difflib.get_close_matches(_fold(text), list(folded), n=n, cutoff=cutoff)
    return [folded[c] for c in close]


def hint(text: object, names: Iterable) -> str:
    """`"; did you mean X?"` (or `X or Y`) for a string near some of `names`, else ``""``."""
    close = nearest(text, names) if isinstance(text, str) else []
    return f"; did you mean {' or '.join(close)}?" if close else ""
