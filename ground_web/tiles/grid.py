"""Pure tile math: XYZ addresses, the TMS row flip, URL templates, image types, attribution.

XYZ (slippy map) tiles count rows from the north (``y = 0`` at the top); MBTiles stores rows in
TMS order, counted from the south. Nothing here does I/O.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass

from ground_web.tiles.errors import TileAddressError

__all__ = [
    "MAX_ZOOM",
    "TileAddress",
    "expand_template",
    "parse_tile_address",
    "plain_attribution",
    "sniff_image_type",
    "template_host",
    "template_problem",
    "tms_row",
]

MAX_ZOOM = 24
"""Deepest zoom level the station accepts (about 2 cm per pixel at the equator)."""
_MAX_DIGITS = 9  # 2**24 - 1 has 8 digits; a longer number is refused before it is converted
_SUBDOMAINS = "abc"
_ATTRIBUTION_MAX_CHARS = 300
_TAG = re.compile(r"<[^>]*>")
# scheme://authority, the start of an absolute URL (RFC 3986), without a URL library
_ABSOLUTE = re.compile(r"(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://(?P<netloc>[^/?#]*)")


@dataclass(frozen=True, order=True)
class TileAddress:
    """One XYZ tile: zoom ``z``, column ``x`` from the west, row ``y`` from the north."""

    z: int
    x: int
    y: int

    @property
    def key(self) -> str:
        """``'z/x/y'``, as messages and the URL write it."""
        return f"{self.z}/{self.x}/{self.y}"


def _whole_number(name: str, text: str) -> int:
    if not (text.isascii() and text.isdigit()) or len(text) > _MAX_DIGITS:
        raise TileAddressError(f"{name} {text!r} is not a whole number of at most 8 digits")
    return int(text)


def parse_tile_address(z: str, x: str, y: str) -> TileAddress:
    """Check a tile address from a URL; the error names the value at fault.

    Parameters
    ----------
    z, x, y
        The path segments as sent: zoom 0..24, column and row 0..2**z - 1.

    Returns
    -------
    TileAddress

    Raises
    ------
    TileAddressError
        A segment is not a plain decimal number, or it is out of range.

    Examples
    --------
    >>> parse_tile_address("2", "3", "1")
    TileAddress(z=2, x=3, y=1)
    >>> parse_tile_address("2", "4", "1")
    Traceback (most recent call last):
    ...
    ground_web.tiles.errors.TileAddressError: x 4 is outside 0..3 at zoom 2
    >>> parse_tile_address("25", "0", "0")
    Traceback (most recent call last):
    ...
    ground_web.tiles.errors.TileAddressError: z 25 is outside 0..24
    """
    zoom = _whole_number("z", z)
    if zoom > MAX_ZOOM:
        raise TileAddressError(f"z {zoom} is outside 0..{MAX_ZOOM}")
    column, row = _whole_number("x", x), _whole_number("y", y)
    last = (1 << zoom) - 1
    for name, value in (("x", column), ("y", row)):
        if value > last:
            raise TileAddressError(f"{name} {value} is outside 0..{last} at zoom {zoom}")
    return TileAddress(zoom, column, row)


def tms_row(z: int, y: int) -> int:
    """The TMS row (counted from the south, as MBTiles stores it) of XYZ row ``y``.

    The flip is its own inverse.

    Examples
    --------
    >>> tms_row(1, 0), tms_row(3, 2), tms_row(3, tms_row(3, 2))
    (1, 5, 2)
    """
    return (1 << z) - 1 - y


def expand_template(template: str, tile: TileAddress, subdomains: str = _SUBDOMAINS) -> str:
    """The URL of one tile: ``{z}``, ``{x}``, ``{y}``, ``{-y}`` (TMS row) and ``{s}`` filled in.

    The subdomain depends only on the tile, so a tile always comes from the same host.

    Examples
    --------
    >>> expand_template("https://{s}.tile.example.org/{z}/{x}/{y}.png", TileAddress(3, 4, 2))
    'https://a.tile.example.org/3/4/2.png'
    >>> expand_template("https://tms.example.org/{z}/{x}/{-y}.jpg", TileAddress(3, 4, 2))
    'https://tms.example.org/3/4/5.jpg'
    """
    return (
        template.replace("{z}", str(tile.z))
        .replace("{x}", str(tile.x))
        .replace("{-y}", str(tms_row(tile.z, tile.y)))
        .replace("{y}", str(tile.y))
        .replace("{s}", subdomains[(tile.x + tile.y) % len(subdomains)])
    )


def template_problem(template: str) -> str | None:
    """What is wrong with an upstream XYZ template, or None if it can be used.

    Examples
    --------
    >>> template_problem("https://{s}.tile.example.org/{z}/{x}/{y}.png") is None
    True
    >>> template_problem("/tiles/{z}/{x}/{y}.png")
    'must be an absolute http:// or https:// URL, got /tiles/{z}/{x}/{y}.png'
    >>> template_problem("https://tile.example.org/{z}/{x}.png")
    'must contain {z}, {x} and {y} (or {-y}), got https://tile.example.org/{z}/{x}.png'
    """
    start = _ABSOLUTE.match(template)
    if start is None or start["scheme"].lower() not in ("http", "https") or not start["netloc"]:
        return f"must be an absolute http:// or https:// URL, got {template}"
    if "{z}" not in template or "{x}" not in template or not re.search(r"\{-?y\}", template):
        return f"must contain {{z}}, {{x}} and {{y}} (or {{-y}}), got {template}"
    return None


def template_host(template: str) -> str:
    """The host of an upstream template, for messages (its path and query may hold a key).

    Examples
    --------
    >>> template_host("https://user:pw@{s}.tile.example.org:8080/{z}/{x}/{y}.png?key=secret")
    '{s}.tile.example.org:8080'
    """
    start = _ABSOLUTE.match(template)
    return "" if start is None else start["netloc"].rpartition("@")[2]


def sniff_image_type(data: bytes) -> str | None:
    """The media type of raster image bytes (PNG, JPEG, GIF, WebP), or None.

    Examples
    --------
    >>> sniff_image_type(b"\\x89PNG\\r\\n\\x1a\\n" + bytes(8))
    'image/png'
    >>> sniff_image_type(b"<html>offline</html>") is None
    True
    """
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return "image/png"
    if data.startswith(b"\xff\xd8\xff"):
        return "image/jpeg"
    if data.startswith((b"GIF87a", b"GIF89a")):
        return "image/gif"
    if len(data) >= 12 and data.startswith(b"RIFF") and data[8:12] == b"WEBP":
        return "image/webp"
    return None


def plain_attribution(text: str) -> str:
    """An attribution as plain text: HTML tags dropped, entities decoded, one line, bounded.

    MBTiles files often carry an HTML attribution; the UI shows text only.

    Examples
    --------
    >>> plain_attribution('<a href="https://osm.org">&copy; OpenStreetMap</a>\\n contributors')
    '© OpenStreetMap contributors'
    """
    flat = " ".join(html.unescape(_TAG.sub(" ", text)).split())
    flat = re.sub(r" ([,.;:)])", r"\1", flat)
    if len(flat) > _ATTRIBUTION_MAX_CHARS:
        flat = flat[: _ATTRIBUTION_MAX_CHARS - 1].rstrip() + "…"
    return flat
