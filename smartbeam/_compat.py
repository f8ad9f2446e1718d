"""Renamed keywords: the old name keeps working for one release and warns."""

from __future__ import annotations

import functools
import warnings

__all__ = ["renamed_keywords"]


def renamed_keywords(**old_to_new):
    """Decorator: accept each old keyword as a deprecated alias of its new name.

    Passing an old name warns (``FutureWarning``, naming both); passing both the old
    and the new name raises ``TypeError``.
    """

    def decorate(func):
        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            for old, new in old_to_new.items():
                if old in kwargs:
                    if new in kwargs:
                        raise TypeError(f"{func.__name__}() got both {new!r} and its deprecated "
                                        f"alias {old!r}; pass only {new!r}")
                    warnings.warn(f"{func.__name__}(): keyword {old!r} is deprecated, use "
                                  f"{new!r}", FutureWarning, stacklevel=2)
                    kwargs[new] = kwargs.pop(old)
            return func(*args, **kwargs)

        wrapper.renamed_keywords = dict(old_to_new)
        return wrapper

    return decorate
