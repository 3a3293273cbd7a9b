"""Safe XML parsing for every XML importer: no DTDs, no entity expansion, no external entities.

Fence files never need a DOCTYPE, so one is refused outright: that closes the "billion laughs"
expansion and external entities (local file reads, network fetches) before any entity is seen.
"""

from __future__ import annotations

from collections.abc import Iterator
from xml.etree.ElementTree import Element, ParseError

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import fromstring

from .model import FenceError

__all__ = ["Element", "children", "local_name", "parse_xml", "text_of"]


def parse_xml(data: bytes, label: str) -> Element:
    """The root element of ``data``; FenceError for unsafe or malformed XML.

    Examples
    --------
    >>> local_name(parse_xml(b"<kml xmlns='http://www.opengis.net/kml/2.2'/>", "KML").tag)
    'kml'
    >>> parse_xml(b"<!DOCTYPE a [<!ENTITY x 'y'>]><a>&x;</a>", "KML")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: KML: XML with a DOCTYPE or entity declarations is ...
    """
    try:
        root: Element = fromstring(
            data, forbid_dtd=True, forbid_entities=True, forbid_external=True
        )
    except DefusedXmlException:
        raise FenceError(
            f"{label}: XML with a DOCTYPE or entity declarations is refused "
            "(entities can expand without bound or read local files)"
        ) from None
    except ParseError as error:
        raise FenceError(f"{label}: not well-formed XML ({error})") from None
    except (LookupError, UnicodeError) as error:  # an unknown or lying encoding declaration
        raise FenceError(f"{label}: XML in an unreadable encoding ({error})") from None
    except ValueError as error:  # expat refuses multi-byte encodings such as UTF-7 or UTF-16
        raise FenceError(
            f"{label}: XML in an encoding the parser cannot read ({error}); save it as UTF-8"
        ) from None
    return root


def local_name(tag: object) -> str:
    """Tag without namespace (``{ns}Polygon`` or ``gml:Polygon`` -> ``Polygon``).

    Examples
    --------
    >>> local_name("{http://www.opengis.net/gml}Polygon"), local_name("gml:Polygon")
    ('Polygon', 'Polygon')
    """
    if not isinstance(tag, str):  # comments and processing instructions
        return ""
    return tag.rsplit("}", 1)[-1].rsplit(":", 1)[-1]


def children(element: Element, name: str) -> Iterator[Element]:
    """Direct children with the local name ``name``.

    Examples
    --------
    >>> root = parse_xml(b"<a><b>1</b><c/><b> 2 </b></a>", "")
    >>> [text_of(root, "b"), len(list(children(root, "b"))), text_of(root, "d")]
    ['1', 2, None]
    """
    return (child for child in element if local_name(child.tag) == name)


def text_of(element: Element, name: str) -> str | None:
    """Stripped text of the first direct child called ``name``, or None."""
    for child in children(element, name):
        return (child.text or "").strip() or None
    return None
