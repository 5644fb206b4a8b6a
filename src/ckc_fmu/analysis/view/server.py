"""The page's HTTP server: the standard library's threading server, loopback by default.

Routes: ``GET /`` the page; ``GET /runs/<id>/`` a run kept by a sweep (``--keep-results``);
``GET /events`` (live pages) a server-sent event stream of row batches; ``POST /stop`` (live
pages) ask the run to stop. Stop is the only action a page can take.

Security: bound to 127.0.0.1 unless told otherwise; any other address needs the token
printed once at start (``?token=...`` on every request, compared in constant time with
:func:`hmac.compare_digest`); a request without it gets 403 and nothing else.
"""
from __future__ import annotations

import hmac
import ipaddress
import secrets
import sys
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable, Optional
from urllib.parse import parse_qs, urlsplit

from ...core.errors import InputError

LOOPBACK = "127.0.0.1"


def is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


class PageServer:
    """Serves ``pages`` (path -> a callable returning the HTML) and, with ``feed``, a live run.

    feed : an object with ``subscribe() -> queue`` and ``unsubscribe(queue)`` (each queue
    yields messages as encoded JSON bytes, None at the end) and ``stop(reason) -> str``."""

    def __init__(self, pages: dict[str, Callable[[], str]], host: str = LOOPBACK, port: int = 0,
                 feed=None) -> None:
        self.pages, self.feed = pages, feed
        self.token: Optional[str] = None if is_loopback(host) else secrets.token_urlsafe(24)
        handler = type("Handler", (_Handler,), {"owner": self})
        try:
            self.httpd = _Server((host, port), handler)
        except OSError as exc:
            raise InputError(f"cannot serve the page on {host}:{port} ({exc.strerror or exc})") from None
        self.httpd.daemon_threads = True
        self.thread: Optional[threading.Thread] = None

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{port}/" + (f"?token={self.token}" if self.token else "")

    def start(self) -> "PageServer":
        self.thread = threading.Thread(target=self.httpd.serve_forever, name="ckc-view", daemon=True)
        self.thread.start()
        return self

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

    def allowed(self, query: dict) -> bool:
        if self.token is None:
            return True
        given = (query.get("token") or [""])[0]
        return hmac.compare_digest(given.encode(), self.token.encode())


class _Server(ThreadingHTTPServer):
    def handle_error(self, request, client_address) -> None:
        """A page closed or reloaded while its answer was being written (ConnectionError: reset,
        broken pipe) is the browser's business: no traceback on the run's console. Anything
        else is reported as the standard library does."""
        if isinstance(sys.exc_info()[1], ConnectionError):
            return
        super().handle_error(request, client_address)


class _Handler(BaseHTTPRequestHandler):
    owner: PageServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args) -> None:  # no request log on the console
        pass

    def _send(self, status: int, body: bytes, ctype: str = "text/plain; charset=utf-8") -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def _route(self) -> Optional[str]:
        url = urlsplit(self.path)
        if not self.owner.allowed(parse_qs(url.query)):
            self._send(HTTPStatus.FORBIDDEN, b"forbidden: this page needs the token printed when it was started\n")
            return None
        return url.path

    def do_GET(self) -> None:
        path = self._route()
        if path is None:
            return
        if path == "/events" and self.owner.feed is not None:
            return self._events()
        if path == "/favicon.ico":  # browsers ask; the page has none
            self.send_response(HTTPStatus.NO_CONTENT)
            self.send_header("Content-Length", "0")
            self.end_headers()
            return None
        page = self.owner.pages.get(path if path.endswith("/") else path + "/")
        if page is None:
            return self._send(HTTPStatus.NOT_FOUND, b"not found\n")
        try:
            body = page().encode("utf-8")
        except Exception as exc:  # a kept run that cannot be read: say so in the page's place, and here
            print(f"ckc-fmu view: cannot show {path}: {exc}", file=sys.stderr, flush=True)
            return self._send(HTTPStatus.INTERNAL_SERVER_ERROR, f"cannot show this run: {exc}\n".encode())
        self._send(HTTPStatus.OK, body, "text/html; charset=utf-8")

    def do_POST(self) -> None:
        path = self._route()
        if path is None:
            return
        if path == "/stop" and self.owner.feed is not None:
            said = self.owner.feed.stop("stopped from the live view")
            return self._send(HTTPStatus.OK, said.encode("utf-8"))
        self._send(HTTPStatus.NOT_FOUND, b"not found\n")

    def _events(self) -> None:
        feed = self.owner.feed
        q = feed.subscribe()
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")
        self.end_headers()
        self.close_connection = True
        try:
            while True:
                msg = q.get()
                if msg is None:
                    break
                self.wfile.write(b"data: " + msg + b"\n\n")  # (encoded once by the feed for every page)
                self.wfile.flush()
        except OSError:  # the page was closed: never the run's concern
            pass
        finally:
            feed.unsubscribe(q)
