"""Fence names and properties as the station stores and shows them: bounded, printable, valid JSON.

A fence name comes from a file someone else wrote; it ends up in the UI, in CSV exports and in
logs. Control characters (NUL, C0, C1) and bidirectional overrides are removed, because they
can hide or reorder what an operator reads ("Trojan Source"); a lone UTF-16 surrogate or a
non-finite number cannot be stored as JSON at all, so such input is refused.
"""

from __future__ import annotations

import math
import re
import unicodedata
from collections.abc import Mapping
from typing import Any

from .model import FenceError

__all__ = ["MAX_NAME_CHARS", "check_properties", "clean_name", "quoted"]

MAX_NAME_CHARS = 200
# Properties nest in real files (KML ExtendedData, ISOXML attributes) but never deeply.
_MAX_PROPERTY_DEPTH = 16
# Bidirectional embeddings, overrides and isolates (Unicode TR 9), and the implicit marks.
_BIDI = "\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069"
_UNWANTED = re.compile(f"[\x00-\x1f\x7f-\x9f{_BIDI}]")


def quoted(name: object, max_chars: int = 60) -> str:
    """``repr`` of a name for an error message: escaped (controls, surrogates) and bounded.

    Examples
    --------
    >>> quoted("North field")
    "'North field'"
    >>> shown = quoted("a" * 100)
    >>> shown[-5:], len(shown)
    ("a...'", 60)
    """
    shown = repr(str(name))
    return shown if len(shown) <= max_chars else shown[: max_chars - 4] + "...'"


def _refuse_surrogates(text: str, what: str) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as error:
        raise FenceError(
            f"{what} holds a lone UTF-16 surrogate {text[error.start]!r} at character "
            f"{error.start + 1}, which is not text; save the file as UTF-8"
        ) from None


def clean_name(name: str | None, where: str) -> tuple[str | None, tuple[str, ...]]:
    """A fence name fit to store and show, and the warnings about what was removed.

    Runs of white space (line breaks, tabs) become one space; other controls and bidi marks
    are removed. A name longer than :data:`MAX_NAME_CHARS` after that, or holding a lone
    surrogate, is refused.

    Examples
    --------
    >>> clean_name("North\\x00\\tfield\\u202e", "KML #1")
    ('North field', ('KML #1: removed 2 control or bidirectional characters from the fence name',))
    >>> clean_name("  ", "x")
    (None, ())
    >>> clean_name("a" * 201, "x")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: x: the fence name is 201 characters long; at most 200 ...
    """
    if name is None:
        return None, ()
    _refuse_surrogates(name, f"{where}: the fence name")
    found = sum(1 for c in _UNWANTED.findall(name) if not c.isspace())
    # Line breaks and tabs between words become one space; the other controls go.
    cleaned = " ".join(_UNWANTED.sub("", " ".join(name.split())).split())
    cleaned = unicodedata.normalize("NFC", cleaned)
    if len(cleaned) > MAX_NAME_CHARS:
        raise FenceError(
            f"{where}: the fence name is {len(cleaned)} characters long; at most "
            f"{MAX_NAME_CHARS} are allowed (is a description in the name field?)"
        )
    warnings: tuple[str, ...] = ()
    if found > 0:
        warnings = (
            f"{where}: removed {found} control or bidirectional characters from the fence name",
        )
    return cleaned or None, warnings


def check_properties(properties: Mapping[str, Any], where: str) -> None:
    """Refuse properties that cannot be stored as JSON: NaN or infinity, lone surrogates.

    Examples
    --------
    >>> check_properties({"crop": "wheat", "ha": [1.5, {"x": None}]}, "GeoJSON feature #1")
    >>> check_properties({"yield": float("nan")}, "GeoJSON feature #1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: GeoJSON feature #1: property 'yield' is nan; JSON ...
    """

    def walk(value: object, path: str, depth: int) -> None:
        if depth > _MAX_PROPERTY_DEPTH:
            raise FenceError(f"{where}: properties nest deeper than {_MAX_PROPERTY_DEPTH} levels")
        if isinstance(value, float) and not math.isfinite(value):
            raise FenceError(
                f"{where}: property {path!r} is {value!r}; JSON has no NaN or infinity "
                "(write null or a number)"
            )
        if isinstance(value, str):
            _refuse_surrogates(value, f"{where}: property {path!r}")
        elif isinstance(value, Mapping):
            for key, item in value.items():
                _refuse_surrogates(str(key), f"{where}: a property name in {path!r}")
                walk(item, f"{path}.{key}" if path else str(key), depth + 1)
        elif isinstance(value, list | tuple):
            for i, item in enumerate(value):
                walk(item, f"{path}[{i}]", depth + 1)

    walk(properties, "", 0)
