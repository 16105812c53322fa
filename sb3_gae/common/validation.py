"""Checks of user input that raise a ``ValueError`` naming the parameter and its allowed range."""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from gymnasium import spaces

__all__ = ["check_bool", "check_net_arch", "check_observation_space", "check_range"]


def check_range(
    name: str, value: Any, low: float, high: float, low_open: bool = False, high_open: bool = False, integer: bool = False
) -> None:
    """
    Raise a ValueError naming ``name`` and its allowed range if ``value`` is not a finite number in it
    (booleans are not numbers here).

    :param name: the parameter's name, for the message
    :param value: the value to check
    :param low: lower bound
    :param high: upper bound
    :param low_open: whether ``low`` itself is excluded
    :param high_open: whether ``high`` itself is excluded
    :param integer: whether the value must be an integer
    """
    kind = numbers.Integral if integer else numbers.Real
    ok = isinstance(value, kind) and not isinstance(value, bool) and bool(np.isfinite(float(value)))
    if ok:
        ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        what = "an integer" if integer else "a number"
        raise ValueError(f"{name} must be {what} in {left}{low}, {high}{right}, got {value!r}")


def check_bool(name: str, value: Any) -> None:
    """Raise a ValueError unless ``value`` is a bool (``"yes"``, ``1`` or ``None`` are refused, not taken as truthy)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")


def check_net_arch(net_arch: Any) -> None:
    """
    Raise a ValueError naming ``net_arch`` unless it is SB3's form: a list of layer widths, or a dict with
    ``pi`` and/or ``vf`` lists; every width a positive integer.

    :param net_arch: the ``policy_kwargs["net_arch"]`` value (``None``: SB3's default)
    """
    if net_arch is None:
        return
    if isinstance(net_arch, dict):
        unknown = set(net_arch) - {"pi", "vf"}
        if unknown:
            raise ValueError(f"net_arch as a dict takes the keys 'pi' and 'vf', got {sorted(unknown)}")
        lists = {f"net_arch[{key!r}]": value for key, value in net_arch.items()}
    else:
        lists = {"net_arch": net_arch}
    for name, widths in lists.items():
        if not isinstance(widths, (list, tuple)):
            raise ValueError(f"{name} must be a list of layer widths (positive integers), got {widths!r}")
        for i, width in enumerate(widths):
            if not isinstance(width, numbers.Integral) or isinstance(width, bool) or width < 1:
                raise ValueError(f"{name}[{i}] must be a layer width, an integer in [1, inf], got {width!r}")


def check_observation_space(space: spaces.Space, name: str = "observation_space") -> None:
    """Raise a ValueError naming the space if a ``Box`` in it (Dict members included) has no elements."""
    if isinstance(space, spaces.Dict):
        for key, subspace in space.spaces.items():
            check_observation_space(subspace, f"{name}[{key!r}]")
    elif isinstance(space, spaces.Box) and int(np.prod(space.shape)) == 0:
        raise ValueError(f"{name} is a Box of shape {space.shape} with no elements: give it at least one dimension")
