"""The viewer's WebSocket accepts its own page only: the Origin rule.

A browser lets any web page open a WebSocket to ``ws://127.0.0.1:8080``; without a check, a
page open in another tab could read the clouds and move the sliders. viser (1.x) does not
check the ``Origin`` header, so :func:`same_origin_only` wraps the ``process_request`` hook
of ``websockets.asyncio.server.serve`` (the websockets library's own extension point) while
a ``ViserServer`` binds, and refuses an upgrade request with ``403 Forbidden`` unless

* it carries no ``Origin`` (not a browser: a script that a web page cannot drive), or its
  ``Origin`` is the page's own, ``http(s)://<Host>``; and
* its ``Host`` names the machine directly: an IP address, ``localhost`` or the host the
  viewer was started on. A name that merely resolves to 127.0.0.1 (DNS rebinding: a
  foreign page makes its own origin look like ours) is refused.
"""

from __future__ import annotations

import http
import ipaddress
from collections.abc import Iterator
from contextlib import contextmanager
from urllib.parse import urlsplit


def allowed(origin: str | None, host_header: str | None, served_host: str) -> bool:
    """Whether a WebSocket upgrade with these ``Origin`` and ``Host`` headers may connect.

    >>> allowed("http://127.0.0.1:8080", "127.0.0.1:8080", "127.0.0.1")
    True
    >>> allowed("http://evil.example", "127.0.0.1:8080", "127.0.0.1")
    False
    >>> allowed("http://evil.example:8080", "evil.example:8080", "127.0.0.1")  # DNS rebinding
    False
    >>> allowed(None, "127.0.0.1:8080", "127.0.0.1")  # a script, not a page
    True
    """
    if not host_header:
        return False
    name = urlsplit(f"//{host_header}").hostname or ""
    if not (_is_ip(name) or name == "localhost" or name == served_host.lower()):
        return False
    if origin is None:
        return True
    return origin.lower() in (f"http://{host_header.lower()}", f"https://{host_header.lower()}")


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


@contextmanager
def same_origin_only(served_host: str) -> Iterator[None]:
    """While the block runs (a ``ViserServer`` being built), servers that websockets starts
    refuse foreign origins (module docstring); the patch is undone when the block ends."""
    import websockets.asyncio.server as ws_server
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    serve = ws_server.serve

    def guarded_serve(*args, process_request=None, **kwargs):
        def check(connection, request):
            if request.headers.get("Upgrade", "").lower() == "websocket" and not allowed(
                    request.headers.get("Origin"), request.headers.get("Host"), served_host):
                return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", Headers(),
                                b"gripper-cvae viewer: this page's origin may not connect\n")
            return process_request(connection, request) if process_request is not None else None

        return serve(*args, process_request=check, **kwargs)

    ws_server.serve = guarded_serve
    try:
        yield
    finally:
        ws_server.serve = serve
