"""Input checks shared by the envs: every constructor option is validated once, at construction, and every
action at each ``step``, with a message that names the parameter (or the action element) and what it accepts
(``TypeError`` for an option of the wrong type, ``ValueError`` for a wrong value and for any bad action).

**The one rule for actions** (every env): an action must be an array-like of real numbers (ints or floats,
not strings, bools, objects or ``None``) of exactly the action space's shape, every element finite; then
values outside the space's [-1, 1] are **clipped** to it (a duty of 1.3 is full duty). Anything else raises
``ValueError``.

**HandParams through JSON**: Gymnasium's ``EnvSpec.to_json`` writes a dataclass option as its
``dataclasses.asdict`` form (nested dicts, tuples as lists), and ``EnvSpec.from_json`` hands that dict back.
:func:`check_hand` accepts a :class:`~hand_urdf.params.HandParams` or exactly that dict form (missing fields
take the dataclass defaults, unknown fields are refused) and returns the ``HandParams``, so a spec
round-trips and the remade env is the same env.
"""

from __future__ import annotations

import dataclasses
import math
import os
import typing
from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np

from hand_urdf.params import HandParams

FLAG_VALUES = (True, False)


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
        raise TypeError(f"{param} must be a bool, one of {list(FLAG_VALUES)}, got {value!r}")
    return bool(value)


# the action dtypes of the fast path: what the envs' Box spaces and SB3/numpy policies produce
_FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def check_action(action: Any, shape: Tuple[int, ...], names: Sequence[str]) -> np.ndarray:
    """The action as a float64 array of ``shape``, clipped to [-1, 1] (module docstring's rule).

    ``names`` (one per element, flat order) name the offending element in the ``ValueError``.
    """
    if type(action) is np.ndarray and action.shape == shape and action.dtype in _FAST_DTYPES and len(shape) == 1:
        # fast path (every env's step, each tick of FingerBench's 1 kHz loop): a flat real array already in
        # [-1, 1] is its float64 copy, the value np.clip returns (-0.0 kept); NaN, inf or an element out of
        # range fails the comparison and takes the general path below, with its clip and its errors
        a = action.astype(np.float64)
        for x in a.tolist():
            if not -1.0 <= x <= 1.0:
                break
        else:
            return a
    expected = f"an array of shape {shape} ({', '.join(names)})"
    if action is None:
        raise ValueError(f"action must be {expected}, got None")
    raw = np.asarray(action)
    if raw.dtype.kind not in "iuf":  # str ('U'/'S'), object ('O'), bool ('b'), complex ('c'): not a duty
        raise ValueError(f"action must be {expected} of real numbers, got dtype {raw.dtype} ({action!r:.80})")
    if raw.shape != shape:
        raise ValueError(f"action must be {expected}, got shape {raw.shape}")
    a = raw.astype(np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad.reshape(-1)))
        raise ValueError(f"action element {i} ({names[i]}) is {a.reshape(-1)[i]}: must be finite")
    return np.clip(a, -1.0, 1.0)


def check_reset_options(options: Optional[Mapping[str, Any]], allowed: Sequence[str] = ()) -> dict:
    """``reset(options=...)``: None or a mapping whose keys are all in ``allowed`` (none by default)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"reset options must be a dict or None, got {options!r}")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}: this env's reset accepts "
                         f"{list(allowed) if allowed else 'no options'}")
    return dict(options)


def check_render_mode(value: object, allowed: Sequence[str] = ("rgb_array", "human")) -> Optional[str]:
    """None, ``"rgb_array"`` (headless TinyRenderer) or ``"human"`` (PyBullet's OpenGL GUI, which needs an X
    display: ``ValueError`` naming ``DISPLAY`` when none is set (the value cannot be honoured on this machine),
    rather than PyBullet's failure at the first reset)."""
    if value is None:
        return None
    check_name("render_mode", value, allowed)
    if value == "human" and not os.environ.get("DISPLAY"):
        raise ValueError("render_mode='human' opens PyBullet's GUI, which needs an X display, but DISPLAY is "
                           "not set: set DISPLAY (e.g. run under xvfb-run or ssh -X), or use "
                           "render_mode='rgb_array' for headless frames")
    return value


def _from_plain(tp: Any, value: Any, where: str) -> Any:
    """``value`` (JSON-plain: dicts, lists, numbers, strings) converted to the annotated type ``tp``."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return dataclass_from_dict(tp, value, where)
    if origin in (tuple, typing.Tuple):
        if not isinstance(value, (list, tuple)):
            raise TypeError(f"{where} must be a list, got {value!r}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_plain(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise ValueError(f"{where} must have {len(args)} elements, got {len(value)}")
        return tuple(_from_plain(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TypeError(f"{where} must be a number, got {value!r}")
        return float(value)
    if tp in (int, str, bool):
        if not isinstance(value, tp) or (tp is int and isinstance(value, bool)):
            raise TypeError(f"{where} must be a {tp.__name__}, got {value!r}")
        return value
    return value


def dataclass_from_dict(cls: type, data: Any, where: str = "hand") -> Any:
    """A (nested, frozen) dataclass from its ``dataclasses.asdict`` form; missing fields take the defaults,
    unknown fields raise ``ValueError``."""
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise TypeError(f"{where} must be a {cls.__name__} or its dict form, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown {cls.__name__} field(s) {unknown}; fields are {sorted(fields)}")
    hints = typing.get_type_hints(cls)
    kwargs = {k: _from_plain(hints[k], v, f"{where}.{k}") for k, v in data.items()}
    return cls(**kwargs)


def check_hand(value: object) -> HandParams:
    """``hand``: a :class:`HandParams`, or its dict form (what ``EnvSpec.from_json`` returns; module docstring)."""
    if isinstance(value, HandParams):
        return value
    if isinstance(value, Mapping):
        return dataclass_from_dict(HandParams, value, "hand")
    raise TypeError(f"hand must be a HandParams or its dict form (dataclasses.asdict), got {type(value).__name__}")
