"""Browser-facing hardening: security headers on every response, the Origin check of /ws/ui.

The UI keeps the operator token in ``localStorage``, so no other site may frame it, script it or
open its websocket with the operator's browser. The static UI has no inline script or style, so
its Content-Security-Policy allows only the station's own files. The API documentation pages
(Swagger UI, ReDoc) come with one inline script, whose SHA-256 is computed from the page itself,
and ReDoc injects its styles at run time, so those pages also allow inline styles.
"""

from __future__ import annotations

import base64
import hashlib
import re
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["DOCS_PATHS", "SecurityHeaders", "content_security_policy", "origin_allowed"]

DOCS_PATHS = frozenset({"/docs", "/redoc", "/docs/oauth2-redirect"})
_INLINE_SCRIPT = re.compile(rb"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", re.S | re.I)
_STATIC_HEADERS = (
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"x-frame-options", b"DENY"),  # for browsers that predate frame-ancestors
    (b"cross-origin-opener-policy", b"same-origin"),
)


def content_security_policy(
    script_hashes: Iterable[str] = (),
    docs_page: bool = False,
) -> str:
    """The CSP header value: own files only, never framed, plus what a page needs.

    Examples
    --------
    >>> csp = content_security_policy()
    >>> "script-src 'self';" in csp and "frame-ancestors 'none'" in csp
    True
    >>> "'unsafe-inline'" in content_security_policy(docs_page=True)
    True
    """
    # Map tiles come from the station (/tiles), whatever their upstream: no other image host.
    images = ["'self'", "data:", "blob:"]
    scripts = ["'self'", *(f"'sha256-{h}'" for h in script_hashes)]
    styles = ["'self'", "'unsafe-inline'"] if docs_page else ["'self'"]
    directives = [
        "default-src 'self'",
        f"script-src {' '.join(scripts)}",
        f"style-src {' '.join(styles)}",
        f"img-src {' '.join(images)}",
        "connect-src 'self'",
        "worker-src 'self' blob:",
        "object-src 'none'",
        "base-uri 'none'",
        "form-action 'self'",
        "frame-ancestors 'none'",
    ]
    return "; ".join(directives)


def inline_script_hashes(html: bytes) -> list[str]:
    """Base64 SHA-256 of each inline ``<script>`` body, as CSP ``'sha256-...'`` wants them.

    Examples
    --------
    >>> inline_script_hashes(b"<script src='a.js'></script><script>go()</script>")
    ['5KYv+PUboo5h+0+YAtGRPbwv5d/QxzHslP4YGnUaxRw=']
    """
    return [
        base64.b64encode(hashlib.sha256(body).digest()).decode("ascii")
        for body in _INLINE_SCRIPT.findall(html)
    ]


class SecurityHeaders:
    """ASGI middleware adding the security headers to every HTTP response.

    HTML pages are read whole (they are small) so that their inline scripts, if any, can be
    allowed by hash; everything else streams through untouched.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app
        self.default_csp = content_security_policy().encode("ascii")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        docs_page = scope.get("path") in DOCS_PATHS
        start: Message | None = None
        body: list[bytes] = []

        async def send_with_headers(message: Message) -> None:
            nonlocal start
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                for name, value in _STATIC_HEADERS:
                    headers[name.decode()] = value.decode()
                if headers.get("content-type", "").startswith("text/html"):
                    start = message  # hold it until the page is read
                    return
                headers["content-security-policy"] = self.default_csp.decode()
                await send(message)
                return
            if start is None:
                await send(message)
                return
            body.append(message.get("body", b""))
            if message.get("more_body", False):
                return
            page = b"".join(body)
            csp = content_security_policy(inline_script_hashes(page), docs_page)
            headers = MutableHeaders(scope=start)
            headers["content-security-policy"] = csp
            if "content-length" in headers and scope.get("method") != "HEAD":
                headers["content-length"] = str(len(page))
            await send(start)
            await send({"type": "http.response.body", "body": page})

        await self.app(scope, receive, send_with_headers)


def origin_allowed(origin: str | None, host: str | None, allowed: Iterable[str]) -> bool:
    """Whether a websocket handshake's Origin may open the UI feed.

    A browser always sends Origin; it must name the station itself (the Host it connected to)
    or one of ``allowed`` (for a UI served from another address, such as a reverse proxy).
    Clients that send no Origin are not browsers and cannot be driven by another site.

    Examples
    --------
    >>> origin_allowed("http://10.0.0.2:8000", "10.0.0.2:8000", [])
    True
    >>> origin_allowed("https://evil.example", "10.0.0.2:8000", [])
    False
    >>> origin_allowed("https://field.example", "127.0.0.1:8000", ["https://field.example"])
    True
    >>> origin_allowed(None, "127.0.0.1:8000", [])
    True
    """
    if origin is None:
        return True
    origin = origin.strip().rstrip("/").lower()
    if origin in {a.strip().rstrip("/").lower() for a in allowed}:
        return True
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or not host:
        return False
    return parts.netloc == host.strip().lower()
