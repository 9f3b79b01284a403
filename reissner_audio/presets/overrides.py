"""``--set`` overrides of a preset's data: dotted keys (``excitation[0].impulse_ns``), TOML
values, and the nesting limit that keeps a hostile value from recursing without bound."""
from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping

from ..errors import ParameterError
from ._fields import _dotted


# ------------------------------------------------------------------------- nesting

#: Deepest nesting of tables and arrays accepted in a preset or a ``--set`` value (the
#: schema's deepest leaf is at 4: ``render.scheme_options.<leaf>`` or a vector in
#: ``[[pickup]]``); deeper data is refused naming its key, before anything recurses.
MAX_NESTING = 32


def _check_nesting(value: object, where: str) -> None:
    """Refuse tables/arrays nested more than :data:`MAX_NESTING` deep (iterative: no
    recursion, whatever the depth), naming the dotted key where the limit is crossed."""
    stack = [(value, where, 0)]
    while stack:
        node, path, depth = stack.pop()
        if isinstance(node, Mapping):
            children = [(v, _dotted(path, str(k)), depth + 1) for k, v in node.items()]
        elif isinstance(node, (list, tuple)):
            children = [(v, f"{path}[{i}]", depth + 1) for i, v in enumerate(node)]
        else:
            continue
        if depth + 1 > MAX_NESTING:
            shown = path if len(path) <= 80 else path[:77] + "…"
            raise ParameterError(shown or "preset", f"tables or arrays nested over {MAX_NESTING} deep", f"nesting at most {MAX_NESTING} deep")
        stack.extend(children)


def _toml(text: str, field: str) -> dict:
    """``tomllib.loads``, with a nesting too deep for its recursive parser named."""
    try:
        return tomllib.loads(text)
    except RecursionError:
        lines = text.splitlines() or [""]
        n = max(range(len(lines)), key=lambda i: lines[i].count("{") + lines[i].count("["))
        key = lines[n].partition("=")[0].strip() if "=" in lines[n] else ""
        where = field if "\n" not in text.strip() else f"{field}: line {n + 1}" + (f" ({key})" if key else "")
        raise ParameterError(where, "tables or arrays nested too deep to parse", f"nesting at most {MAX_NESTING} deep") from None


# ----------------------------------------------------------------------- overrides

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)(?:\[(\d+)\])?")
_KEY_FORM = "a dotted key such as render.duration_s or excitation[0].impulse_ns"


def _split_key(key: object) -> list[tuple[str, int | None]]:
    if not isinstance(key, str):
        raise ParameterError("--set", key, _KEY_FORM)
    parts = []
    for seg in key.strip().split("."):
        m = _SEGMENT.fullmatch(seg.strip())
        if m is None:
            raise ParameterError("--set", key, _KEY_FORM)
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return parts


def _plain(value: object) -> object:
    """Tuples to lists, mappings to dicts (so overrides look like parsed TOML)."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def parse_override(text: str) -> tuple[str, object]:
    """Parse one ``--set KEY=VALUE``: the key dotted, the value TOML.

    ``1`` is an int, ``1.5`` a float, ``"x"`` or a bare word a string, ``[0, 1, 0]`` a
    list, ``true`` a bool, ``{shape = "circle", radius_m = 0.004}`` a table.

    Raises
    ------
    ParameterError
        Field ``"--set"``: no ``=``, a malformed key, an empty value, or a quoted /
        bracketed value that is not valid TOML.
    """
    form = "KEY=VALUE, e.g. render.duration_s=1.5 or pickup[1].direction=[0,1,0]"
    if not isinstance(text, str) or "=" not in text:
        raise ParameterError("--set", text, form)
    key, _, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    _split_key(key)
    if not raw:
        raise ParameterError("--set", text, form + " (a value after '=')")
    if "\n" in raw or "\r" in raw:
        raise ParameterError("--set", text, "a value on one line")
    try:
        parsed = _toml(f"v = {raw}", key)
    except tomllib.TOMLDecodeError as exc:
        if raw[0] in "[{\"'":
            raise ParameterError("--set", text, f"{form} with a valid TOML value ({exc})") from None
        return key, raw  # a bare word is a string
    if set(parsed) != {"v"}:
        raise ParameterError("--set", text, form + " (one value)")
    _check_nesting(parsed["v"], key)
    return key, parsed["v"]
