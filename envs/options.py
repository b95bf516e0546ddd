"""Option checks shared by the envs: every option is validated once, at construction, with a message that
names the parameter and what it accepts (``TypeError`` for a wrong type, ``ValueError`` for a wrong value)."""

from __future__ import annotations

from typing import Sequence

import numpy as np


def check_name(param: str, value: object, allowed: Sequence[str]) -> str:
    """A named option: a str among ``allowed`` (TypeError for another type, ValueError for another name)."""
    if not isinstance(value, str):
        raise TypeError(f"{param} must be a str, one of {list(allowed)}, got {value!r}")
    if value not in allowed:
        raise ValueError(f"{param} must be one of {list(allowed)}, got {value!r}")
    return value


def check_flag(param: str, value: object) -> bool:
    """A switch: exactly a bool (a string such as 'False' or the int 1 would be truthy, so they are refused)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{param} must be a bool, got {value!r}")
    return bool(value)
