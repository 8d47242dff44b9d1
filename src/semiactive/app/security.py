"""Loopback by default; on any other host a token is required on every request.

The token is accepted as ``?token=T`` (the printed URL, as Jupyter does), as
``Authorization: Bearer T`` (scripts) or as the ``semiactive_token`` cookie that the first
page response sets, so the page's own requests (static files, websocket, API) carry it.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs

COOKIE = "semiactive_token"


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def choose_token(host: str, token: str | None) -> str | None:
    """The token a server on ``host`` requires: the given one, a new one off loopback, or None."""
    if token:
        return token
    return None if is_loopback(host) else secrets.token_urlsafe(24)


class TokenMiddleware:
    """Pure ASGI middleware: refuses HTTP (401) and websocket connections without the token.

    Parameters
    ----------
    app : ASGI application
        The wrapped application.
    token : str
        The required token.
    """

    def __init__(self, app: Any, token: str) -> None:
        self.app = app
        self.token = token

    def _presented(self, scope: dict[str, Any]) -> tuple[str | None, bool]:
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if "token" in query:
            return query["token"][0], True
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            return auth[7:].strip(), False
        cookie = SimpleCookie()
        try:
            cookie.load(headers.get("cookie", ""))
        except Exception:  # a malformed cookie header is simply no token
            return None, False
        morsel = cookie.get(COOKIE)
        return (morsel.value if morsel else None), False

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        given, from_query = self._presented(scope)
        ok = given is not None and hmac.compare_digest(given.encode(), self.token.encode())
        if not ok:
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008})
                return
            body = b'{"detail":"token: missing or wrong; valid: the token printed by semiactive panel"}'
            await send({"type": "http.response.start", "status": 401,
                        "headers": [(b"content-type", b"application/json")]})  # fmt: skip
            await send({"type": "http.response.body", "body": body})
            return
        if not from_query or scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_cookie(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                cookie = f"{COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict"
                message.setdefault("headers", []).append((b"set-cookie", cookie.encode()))
            await send(message)

        await self.app(scope, receive, send_with_cookie)
