"""Results of the core's costly pure steps kept across cleans, for a redo with one setting
changed (issue 17 §1: a redo-panel change of Min Pop re-cleans every bone).

A clean is a chain of pure steps (the smoother's solves, the noise estimates, the rotation's
search reference); a setting such as the smallest pop repaired enters only some decisions.
Until a bone's first decision that the new value changes, every step sees exactly the inputs
it saw before - the same bytes - and its stored result is the one it would compute again. So
each step is looked up by a digest of all its inputs (array bytes, shapes, dtypes and every
other argument): a hit returns a copy of the stored result, bit for bit what the step returns,
and the clean comes out the same as without the memo. Nothing depends on the setting's
meaning, so no step can be reused wrongly.

A :class:`Memo` is active only inside ``with using(memo):`` (a context variable: threads
and other callers are unaffected); without one, every step computes as it always did.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import OrderedDict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

import numpy as np


class Memo:
    """Step results by input digest, at most ``max_bytes`` of them: past that the least
    recently used are dropped (``evict``), or nothing more is kept (``evict=False``: a redo
    that cleans the bones in the same order finds the first ones instead of none - with
    eviction each bone's steps would push out the next bone's before the redo reaches them).

    Attributes
    ----------
    hits, misses : int
        Lookups that found a stored result / computed it (for tests and benchmarks).
    """

    def __init__(self, max_bytes: int = 192 * 2**20, evict: bool = True) -> None:
        self.max_bytes = max_bytes
        self.evict = evict
        self._items: OrderedDict[bytes, tuple[Any, int]] = OrderedDict()
        self._bytes = 0
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._items)

    @property
    def nbytes(self) -> int:
        """Bytes of the stored arrays."""
        return self._bytes

    def clear(self) -> None:
        self._items.clear()
        self._bytes = 0

    def lookup(self, key: bytes) -> Any | None:
        item = self._items.get(key)
        if item is None:
            self.misses += 1
            return None
        self.hits += 1
        self._items.move_to_end(key)
        return _copy(item[0])

    def store(self, key: bytes, value: Any) -> None:
        if key in self._items:
            return
        size = _nbytes(value)
        if size > self.max_bytes or (not self.evict and self._bytes + size > self.max_bytes):
            return
        self._items[key] = (_copy(value), size)
        self._bytes += size
        while self._bytes > self.max_bytes:
            _, (_, old) = self._items.popitem(last=False)
            self._bytes -= old


_ACTIVE: ContextVar[Memo | None] = ContextVar("mocap_clean_core_memo", default=None)


@contextmanager
def using(memo: Memo | None) -> Iterator[Memo | None]:
    """Make ``memo`` the active one inside the block (None: none, every step computed)."""
    token = _ACTIVE.set(memo)
    try:
        yield memo
    finally:
        _ACTIVE.reset(token)


def active() -> Memo | None:
    """The memo of the enclosing :func:`using` block, or None."""
    return _ACTIVE.get()


def digest(name: str, *parts: Any) -> bytes:
    """A digest of a step's name and inputs: arrays by shape, dtype and bytes, anything else
    by its ``repr`` (numbers, strings, tuples of them)."""
    h = hashlib.sha1(name.encode(), usedforsecurity=False)  # (the fastest here: SHA-NI)
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(repr((p.shape, p.dtype.str)).encode())
            h.update(np.ascontiguousarray(p).tobytes())
        else:
            h.update(repr((type(p).__name__, p)).encode())
        h.update(b"|")
    return h.digest()


def cached(name: str, compute: Callable[[], Any], *parts: Any) -> Any:
    """``compute()``, or its stored result for the same ``name`` and input ``parts`` when a
    memo is active (a copy: callers may write to theirs)."""
    memo = _ACTIVE.get()
    if memo is None:
        return compute()
    key = digest(name, *parts)
    hit = memo.lookup(key)
    if hit is not None:
        return hit
    value = compute()
    memo.store(key, value)
    return value


def _copy(value: Any) -> Any:
    """Arrays copied, in tuples, lists and dataclasses too (frozen ones' other fields are
    immutable: shared)."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):
        return tuple(_copy(v) for v in value)
    if isinstance(value, list):
        return [_copy(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: _copy(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return dataclasses.replace(value, **{k: v for k, v in fields.items() if v is not None})
    return value


def _nbytes(value: Any) -> int:
    if isinstance(value, np.ndarray):
        return value.nbytes
    if isinstance(value, tuple | list):
        return sum(_nbytes(v) for v in value) + 64
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return sum(_nbytes(getattr(value, f.name)) for f in dataclasses.fields(value)) + 64
    return 64
