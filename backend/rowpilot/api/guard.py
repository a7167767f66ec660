"""The server's front door: an ASGI middleware that refuses what must never reach a route.

Every HTTP request and WebSocket passes it before routing, on the event loop, in a few µs:

* ``Host`` must be one the server answers to (``serve --allowed-host``; by default the listen
  address, ``localhost`` and this machine's own IP addresses), so a page on another site that
  re-points its DNS name at the robot (DNS rebinding) cannot drive it from a browser;
* a body larger than its route's limit is refused from ``Content-Length`` before a byte of it is
  read, and a body without one (chunked) is counted while it streams and cut off at the limit;
* a control call without the operator token is refused before its body is read.

The refusals are 4xx with a JSON ``{"detail"}`` and ``Connection: close``: the server stops
reading a body it will not use. ``POST /api/estop`` passes every check (engaging a stop is safe
from anyone, whatever they send); its route engages first and reads at most a few KiB after.
"""

from __future__ import annotations

import functools
import ipaddress
import json
import re
import socket
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

#: A JSON control body is a few hundred bytes; this leaves room without inviting abuse.
DEFAULT_BODY_LIMIT = 64 * 1024
#: A field file (the folder's five files, or one GeoJSON/KML/TASKDATA.XML).
UPLOAD_BODY_LIMIT = 5_000_000
#: The emergency stop's body is metadata: what is read of it for the log.
ESTOP_BODY_LIMIT = 4 * 1024
ESTOP_PATH = "/api/estop"


class BodyTooLarge(HTTPException):
    """A streamed body passed its route's limit (raised from ``receive``; an HTTPException so
    that the route's body parsing lets it through as the 413 it is)."""

    def __init__(self, limit: int) -> None:
        super().__init__(
            413,
            detail=f"request body over this call's limit of {limit} bytes",
            headers={"Connection": "close"},
        )
        self.limit = limit


@dataclass(frozen=True, slots=True)
class RouteRule:
    """What the guard knows of one route: its methods and path, whether it needs the operator
    token, and its body limit."""

    methods: frozenset[str]
    path: re.Pattern[str]
    operator: bool
    body_limit: int


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


@functools.lru_cache(maxsize=256)
def is_local_address(host: str) -> bool:
    """Whether an IP address is one of this machine's (it can bind a socket to it)."""
    try:
        addr = ipaddress.ip_address(host)
    except ValueError:
        return False
    family = socket.AF_INET6 if addr.version == 6 else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_DGRAM) as s:
            s.bind((host, 0))
    except OSError:
        return False
    return True


def split_host(value: str) -> str:
    """The host name of a ``Host`` header (``name``, ``name:port``, ``[v6]:port``), lower case."""
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        return value[1:end] if end > 0 else value
    if value.count(":") == 1:
        return value.split(":", 1)[0]
    return value


class HostPolicy:
    """Which ``Host`` names the server answers to.

    Args:
        allowed: names given with ``--allowed-host`` (``*``: any).
        listen_host: the address uvicorn listens on; a wildcard (``0.0.0.0``, ``::``) adds
            every address of this machine.
    """

    def __init__(self, allowed: Iterable[str], listen_host: str) -> None:
        names = {split_host(a) for a in allowed if a.strip()}
        self.any = "*" in names
        listen = split_host(listen_host)
        self.wildcard = listen in ("0.0.0.0", "::", "")
        self.names = names | {"localhost", "127.0.0.1", "::1"}
        if not self.wildcard:
            self.names.add(listen)

    def allows(self, host_header: str | None) -> bool:
        """Whether a request with this ``Host`` header is served."""
        if self.any:
            return True
        if not host_header:
            return False
        host = split_host(host_header)
        if host in self.names:
            return True
        # An address literal cannot be a rebinding attack; it must still be this machine's.
        return self.wildcard and _is_ip(host) and is_local_address(host)


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return str(value.decode("latin-1"))
    return None


class RequestGuard:
    """The ASGI middleware (see the module docstring).

    Args:
        app: the application.
        rules: the routes, from :func:`route_rules` (resolved lazily on the first request:
            routes are mounted after the middleware is added).
        hosts: the ``Host`` policy.
        token_ok: whether an ``Authorization`` header carries the operator token.
    """

    def __init__(
        self,
        app: ASGIApp,
        *,
        rules: Callable[[], list[RouteRule]],
        hosts: HostPolicy,
        token_ok: Callable[[str | None], bool],
    ) -> None:
        self.app = app
        self._rules_factory = rules
        self._rules: list[RouteRule] | None = None
        self.hosts = hosts
        self.token_ok = token_ok

    def _rule(self, method: str, path: str) -> RouteRule | None:
        if self._rules is None:
            self._rules = self._rules_factory()
        for rule in self._rules:
            if method in rule.methods and rule.path.match(path):
                return rule
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        method = scope.get("method", "GET")
        path = scope.get("path", "")
        if kind == "http" and method == "POST" and path == ESTOP_PATH:
            await self.app(scope, receive, send)  # nothing may keep a stop from engaging
            return
        host = _header(scope, b"host")
        if not self.hosts.allows(host):
            detail = (
                f"host {host!r} is not one this server answers to: reach it by its address, "
                "or start it with --allowed-host NAME"
                if host
                else "a Host header is required"
            )
            if kind == "websocket":
                await send({"type": "websocket.close", "code": 1008, "reason": "host not allowed"})
                return
            await _refuse(send, 400, detail)
            return
        if kind == "websocket":
            await self.app(scope, receive, send)
            return
        rule = self._rule(method, path)
        limit = rule.body_limit if rule is not None else DEFAULT_BODY_LIMIT
        length_text = _header(scope, b"content-length")
        has_body = length_text not in (None, "0") or _header(scope, b"transfer-encoding")
        length: int | None = None
        if length_text is not None:
            try:
                length = int(length_text)
                if length < 0:
                    raise ValueError
            except ValueError:
                await _refuse(send, 400, f"Content-Length {length_text!r} is not a byte count")
                return
        if (
            rule is not None
            and rule.operator
            and not self.token_ok(_header(scope, b"authorization"))
        ):
            # Refused before the body is read: an unauthenticated upload costs nothing.
            await _refuse(
                send,
                401,
                "operator token required: send 'Authorization: Bearer <token>'",
                close=bool(has_body),
                extra=[(b"www-authenticate", b"Bearer")],
            )
            return
        if length is not None and length > limit:
            await _refuse(
                send,
                413,
                f"request body of {length} bytes is over this call's limit of {limit} bytes",
            )
            return
        if not has_body:
            await self.app(scope, receive, send)
            return
        await self._counted(scope, receive, send, limit)

    async def _counted(self, scope: Scope, receive: Receive, send: Send, limit: int) -> None:
        """Pass the request on, cutting its body off at ``limit`` bytes."""
        received = 0
        started = False
        complete = False

        async def counting_receive() -> Message:
            nonlocal received, complete
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
                complete = not message.get("more_body", False)
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                if not complete:
                    # Answered before the body was read: close rather than read the rest.
                    headers = [h for h in message.get("headers", []) if h[0] != b"connection"]
                    message = {**message, "headers": [*headers, (b"connection", b"close")]}
            await send(message)

        try:
            await self.app(scope, counting_receive, tracking_send)
        except BodyTooLarge as exc:
            if started:
                raise
            await _refuse(send, 413, str(exc.detail))


async def _refuse(
    send: Send,
    status: int,
    detail: str,
    *,
    close: bool = True,
    extra: list[tuple[bytes, bytes]] | None = None,
) -> None:
    body = json.dumps({"detail": detail}).encode()
    headers = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
        *(extra or []),
    ]
    if close:
        headers.append((b"connection", b"close"))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


def route_rules(
    routes: Iterable[Any],
    needs_operator: Callable[[Any], bool],
    limits: dict[tuple[str, str], int],
) -> list[RouteRule]:
    """The guard's rules for an application's API routes.

    Args:
        routes: the app's routes (``app.routes``).
        needs_operator: whether a route depends on the operator token.
        limits: body limits by ``(method, path template)``; others get
            :data:`DEFAULT_BODY_LIMIT`.
    """
    rules = []
    for route in routes:
        regex = getattr(route, "path_regex", None)
        methods = getattr(route, "methods", None)
        if regex is None or not methods:
            continue
        path = getattr(route, "path", "")
        limit = max(
            (limits.get((m, path), DEFAULT_BODY_LIMIT) for m in methods),
            default=DEFAULT_BODY_LIMIT,
        )
        rules.append(RouteRule(frozenset(methods), regex, needs_operator(route), limit))
    return rules
