"""Errors raised by :mod:`dem_core` for bad user input.

``dem_core`` is independent of any application package, so it carries its
own exception: :class:`DemInputError` is a :class:`ValueError` subclass with a
one-line message naming the offending argument.
"""
from __future__ import annotations


class DemInputError(ValueError):
    """Bad input to a ``dem_core`` function or class (one-line message).

    Parameters
    ----------
    message : str
        What is wrong.
    key : str, optional
        The argument or parameter concerned; prefixed to the message.
    """

    def __init__(self, message: str, *, key: str | None = None):
        self.key = key
        self.detail = message
        text = f"{key}: {message}" if key else message
        super().__init__(text)
