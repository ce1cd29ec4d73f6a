"""Argument checks shared by every module (as scipy.signal validates ``fs`` in one place).

Each check raises :class:`TypeError` for a value of the wrong type and :class:`ValueError` for a wrong value, with
a message naming the argument.
"""

from __future__ import annotations

import math
import warnings
from numbers import Real

import numpy as np

from .conventions import IMU

__all__ = ["check_fs", "check_positive", "check_signal", "check_log", "renamed"]


def check_positive(value, name: str) -> float:
    """``value`` as a finite positive float.

    Raises
    ------
    TypeError
        If ``value`` is not a real number.
    ValueError
        If it is not finite or not positive.
    """
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and positive, got {value!r}")
    return v


def check_fs(fs, name: str = "fs") -> float:
    """A sample rate [Hz]: a finite positive float."""
    return check_positive(fs, name)


def check_signal(x, name: str = "x", *, min_length: int = 1, ndim: tuple[int, ...] = (1, 2),
                 finite: bool = True) -> np.ndarray:
    """``x`` as a float array of samples along axis 0.

    Parameters
    ----------
    x : array_like
        Samples, shape (N,) or (N, k).
    name : str
        The argument's name, for messages.
    min_length : int
        Fewest samples accepted.
    ndim : tuple of int
        Accepted numbers of dimensions.
    finite : bool
        Whether NaN/inf are refused.

    Raises
    ------
    TypeError
        If ``x`` is not numeric.
    ValueError
        For a wrong shape, too few samples or non-finite values.
    """
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of numbers, got {type(x).__name__}") from None
    if a.ndim not in ndim:
        raise ValueError(f"{name} must have {' or '.join(map(str, ndim))} dimension(s), got shape {a.shape}")
    if a.shape[0] < min_length:
        raise ValueError(f"{name} needs at least {min_length} samples, got {a.shape[0]}")
    if finite and not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite values (NaN or inf) at sample {int(np.flatnonzero(~np.isfinite(a.reshape(len(a), -1)).any(axis=1))[0])}")
    return a


def check_log(log, columns=IMU, name: str = "log"):
    """``log`` if it is a log frame (a :class:`pandas.DataFrame` with ``attrs['fs']``) holding ``columns``.

    Raises
    ------
    TypeError
        If ``log`` is not a DataFrame.
    ValueError
        If columns are missing or the sample rate is not known.
    """
    import pandas as pd

    if not isinstance(log, pd.DataFrame):
        raise TypeError(f"{name} must be a pandas.DataFrame (see imuvib.io), got {type(log).__name__}")
    missing = [c for c in columns if c not in log.columns]
    if missing:
        raise ValueError(f"{name} lacks column(s) {', '.join(missing)}")
    if "fs" not in log.attrs:
        raise ValueError(f"{name} has no sample rate: attrs['fs'] is missing")
    check_fs(log.attrs["fs"], f"{name}.attrs['fs']")
    return log


def renamed(old_name: str, old_value, new_name: str, new_value, *, default=None, where: str = ""):
    """The value of a renamed keyword argument, accepting the old name with a :class:`DeprecationWarning`.

    Parameters
    ----------
    old_name, new_name : str
        The old and the new argument names.
    old_value : object
        What the caller passed under the old name (None: not passed).
    new_value : object
        What the caller passed under the new name.
    default : object
        The new argument's default, to tell whether both names were given.
    where : str
        The function's name, for messages.

    Raises
    ------
    TypeError
        If both names were given.
    """
    if old_value is None:
        return new_value
    if new_value != default:
        raise TypeError(f"{where}: give {new_name}= or {old_name}=, not both")
    warnings.warn(f"{where}: {old_name}= is deprecated; use {new_name}= (the same value, its unit in the name)",
                  DeprecationWarning, stacklevel=3)
    return old_value
