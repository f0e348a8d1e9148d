"""A small TOML writer for the scene files (Python's ``tomllib`` only reads).

Supports what scenes hold: tables, arrays of tables, strings, booleans,
integers, finite floats and arrays of scalars.
"""

from __future__ import annotations

import json
import math
import re

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k, ensure_ascii=False)


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML cannot hold the non-finite number {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table(v) -> bool:
    return isinstance(v, dict)


def _is_table_array(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _emit(lines: list, table: dict, prefix: str):
    plain = [(k, v) for k, v in table.items()
             if v is not None and not _is_table(v) and not _is_table_array(v)]
    for k, v in plain:
        lines.append(f"{_key(k)} = {_scalar(v)}")
    for k, v in table.items():
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if _is_table(v):
            lines.append("")
            lines.append(f"[{name}]")
            _emit(lines, v, name)
        elif _is_table_array(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{name}]]")
                _emit(lines, item, name)


def dumps(data: dict, header: str = "") -> str:
    """Serialise a nested dict to TOML text (``None`` values are omitted)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    _emit(lines, data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
