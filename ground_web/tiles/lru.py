"""Pure least-recently-used decisions for the tile cache: what to evict so a new tile fits."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeVar

__all__ = ["eviction_plan", "mb_to_bytes"]

K = TypeVar("K")
BYTES_PER_MB = 1_000_000


def mb_to_bytes(size_mb: float) -> int:
    """A size in megabytes (10**6 bytes, as the setting counts them) as whole bytes.

    Examples
    --------
    >>> mb_to_bytes(500), mb_to_bytes(0.004)
    (500000000, 4000)
    """
    return int(size_mb * BYTES_PER_MB)


def eviction_plan(
    oldest_first: Iterable[tuple[K, int]],
    held_bytes: int,
    incoming_bytes: int,
    bound_bytes: int,
) -> list[K] | None:
    """The entries to evict, least recently used first, so that a new one fits in the bound.

    Parameters
    ----------
    oldest_first
        ``(key, size_bytes)`` of the stored entries, least recently used first. It is read
        lazily and only as far as needed, so a database cursor can be passed.
    held_bytes
        What the stored entries take now.
    incoming_bytes
        The size of the entry to store.
    bound_bytes
        What all entries together may take at most.

    Returns
    -------
    list or None
        The keys to evict (possibly none), or None if the entry can never fit: it is larger
        than the bound itself, so it is not stored and nothing is evicted for it.

    Examples
    --------
    >>> entries = [("a", 40), ("b", 30), ("c", 30)]
    >>> eviction_plan(entries, held_bytes=100, incoming_bytes=50, bound_bytes=120)
    ['a']
    >>> eviction_plan(entries, held_bytes=100, incoming_bytes=20, bound_bytes=120)
    []
    >>> eviction_plan(entries, held_bytes=100, incoming_bytes=121, bound_bytes=120) is None
    True
    """
    if incoming_bytes > bound_bytes:
        return None
    victims: list[K] = []
    remaining = held_bytes
    if remaining + incoming_bytes <= bound_bytes:
        return victims
    for key, size_bytes in oldest_first:
        victims.append(key)
        remaining -= size_bytes
        if remaining + incoming_bytes <= bound_bytes:
            break
    return victims
