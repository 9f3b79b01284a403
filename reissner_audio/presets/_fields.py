"""What a preset error names: the dotted field of a key, and a did-you-mean hint."""
from __future__ import annotations

import difflib
from collections.abc import Iterable

from ..errors import PresetError


class PresetFieldError(PresetError):
    """An unknown, misplaced or missing key (or a bad index) in a preset or override.

    Parameters
    ----------
    field : str
        Dotted name of the key, e.g. ``"beam.lenght_m"`` or ``"excitation[2]"``.
    message : str
        The whole message (it starts with the field).
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(message)


def _dotted(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _hint(word: object, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _unknown(where: str, key: object, allowed: Iterable[str]) -> PresetFieldError:
    allowed = list(allowed)
    field = _dotted(where, str(key))
    hint = _hint(key, allowed)
    if hint:
        return PresetFieldError(field, f"{field} is not a known key{hint}")
    place = f"in [{where}]" if where else "at the top level"
    return PresetFieldError(field, f"{field} is not a known key (keys {place}: {', '.join(allowed)})")
