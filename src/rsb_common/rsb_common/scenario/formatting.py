"""How scenario problems name keys, values and barrels in their messages."""
from __future__ import annotations

import numbers
from typing import Any, Sequence


def _barrel_name(barrel_id: int | None, index: int, list_path: str = "barrels") -> str:
    return f"barrel {barrel_id}" if barrel_id is not None else f"{list_path}[{index}]"


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _key_path(path: str, key: Any) -> str:
    return f"{path}.{key}" if path else str(key)


def _show(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _ids(ids: Sequence[int]) -> str:
    return ", ".join(map(str, ids))


def _plain(value: Any) -> Any:
    """Tuples to lists, recursively (yaml.safe_dump cannot write tuples)."""
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value
