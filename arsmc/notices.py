"""Warnings that travel with a run: recorded while it is built and run, kept with it.

:func:`recorded` collects the warnings raised in its block (each message once), hands
them to the caller as a list of strings, and raises them again for the caller's own
handlers: the command line prints them as ``arsmc: warning: ...`` lines (or, with
``--quiet``, not at all), and the run saves them (``metrics.json``'s ``warnings``, a
sweep's ``warnings`` column), so a warning is never lost by being silenced.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

__all__ = ["recorded"]

_NOT_KEPT = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


@contextlib.contextmanager
def recorded(reraise: bool = True) -> Iterator[list[str]]:
    """Collect the warnings of the block into the yielded list (filled when it ends).

    Args:
        reraise: Raise each collected warning again once the block has ended, for the
            handlers outside (off in sweep workers, whose rows carry them instead).
    """
    messages: list[str] = []
    kept: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                yield messages
            finally:
                kept = [w for w in caught if not issubclass(w.category, _NOT_KEPT)]
    finally:
        seen: set[str] = set()
        for item in kept:
            text = " ".join(str(item.message).split())
            if text in seen:
                continue
            seen.add(text)
            messages.append(text)
            if reraise:
                warnings.warn_explicit(item.message, item.category, item.filename, item.lineno)
