"""The HTTP side of `hotswarm serve`: routes, the served paths and nothing else, errors as pages that keep it running.

Standard library only (http.server): the explorer is a local, single-user tool, and every answer
is a small JSON document computed by hotswarm.web.views, so an ASGI stack would add a dependency
and nothing a user sees. The page, its script and its style ship in hotswarm/web/static.
"""

from __future__ import annotations

import ipaddress
import json
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlsplit

from adversaries.scenario import SCHEDULE_FORMAT

from . import views
from .views import ViewError

STATIC = Path(__file__).with_name("static")
STATIC_FILES = {p.name: p for p in STATIC.iterdir() if p.is_file()}  # a fixed set, listed once: no path reaches outside it
CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                 ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml"}


@dataclass(frozen=True)
class Source:
    """One served thing: a saved schedule, an audit output folder or a trials output folder."""

    id: str
    kind: str  # "schedule", "audit" or "trials"
    path: Path
    name: str


class SourceError(ValueError):
    """A PATH on the command line that the explorer cannot serve."""


def _is_schedule(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8") as handle:
            head = handle.read(4096)
    except OSError:
        return False
    return SCHEDULE_FORMAT in head


def discover(paths: list[str]) -> list[Source]:
    """The sources named on the command line, and the schedules inside the folders among them,
    each with a stable id (s0, s1, ... in command-line order, then by path)."""
    found: list[tuple[str, Path, str]] = []
    for text in paths:
        path = Path(text)
        report = views.read_audit_report(path) if path.is_file() else None
        if report is not None:
            found.append(("audit", path.resolve(), path.name))
            out = Path(report.get("out", path.parent))
            found += [("schedule", p.resolve(), f"{out.name}/{p.relative_to(out)}")
                      for p in sorted(out.rglob("*.json")) if _is_schedule(p)] if out.is_dir() else []
        elif path.is_file():
            found.append(("schedule", path.resolve(), path.name))
        elif (path / "results.json").is_file():
            found.append(("trials", path.resolve(), path.name or str(path)))
            found += [("schedule", p.resolve(), f"{path.name}/{p.relative_to(path)}")
                      for p in sorted(path.glob("violations/*.json")) if _is_schedule(p)]
        elif path.is_dir():
            found.append(("audit", path.resolve(), path.name or str(path)))
            found += [("schedule", p.resolve(), f"{path.name}/{p.relative_to(path)}")
                      for p in sorted(path.rglob("*.json")) if _is_schedule(p)]
        else:
            raise SourceError(f"{text}: no such file or folder")
    unique, seen = [], set()
    for kind, path, name in found:
        if (kind, path) not in seen:
            seen.add((kind, path))
            unique.append(Source(f"s{len(unique)}", kind, path, name))
    return unique


@dataclass
class Explorer:
    """What the server serves: the sources, and the model an interactive walk explores."""

    sources: list[Source]
    walk: views.Walk | None = None
    default: str | None = None  # the source `/` opens: the only PATH, when one was given
    _cache: dict = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @classmethod
    def from_paths(cls, paths: list[str], walk: views.Walk | None = None) -> Explorer:
        sources = discover(paths)
        return cls(sources, walk, sources[0].id if len(paths) == 1 else None)

    def source(self, identifier: str) -> Source:
        for source in self.sources:
            if source.id == identifier:
                return source
        raise LookupError(f"no source {identifier!r} is served")

    def cached(self, key, make):
        with self._lock:
            if key in self._cache:
                return self._cache[key]
        value = make()
        with self._lock:
            self._cache[key] = value
        return value

    def index(self) -> dict:
        return {"sources": [{"id": s.id, "kind": s.kind, "name": s.name} for s in self.sources], "default": self.default,
                "explore": self.walk.label if self.walk else None}

    def view(self, identifier: str) -> dict:
        source = self.source(identifier)
        if source.kind == "schedule":
            return self.cached(("schedule", identifier),
                               lambda: views.counterexample_view(views.load_schedule(source.path), source.name,
                                                                 self._replayed(source)))
        if source.kind == "audit":
            ids = {s.path: s.id for s in self.sources if s.kind == "schedule"}
            return views.audit_view(source.path, ids)
        return views.trials_view(source.path)

    def chart(self, identifier: str) -> dict:
        source = self.source(identifier)
        if source.kind != "schedule":
            raise LookupError(f"source {identifier} is not a schedule")
        return self.cached(("chart", identifier), lambda: views.chart_view(views.load_schedule(source.path), source.name,
                                                                           self._replayed(source)))

    def _replayed(self, source: Source):
        """A schedule's replay, made once for its step view and its chart."""
        return self.cached(("replay", source.id), lambda: views.replayed(views.load_schedule(source.path)))

    def trial(self, identifier: str, row: int) -> dict:
        source = self.source(identifier)
        if source.kind != "trials":
            raise LookupError(f"source {identifier} is not a trials folder")
        return self.cached(("trial", identifier, row), lambda: views.trial_replay_view(source.path, row))

    def explore(self, path: list[int]) -> dict:
        if self.walk is None:
            raise LookupError("no model to explore: start hotswarm serve with --model or --scenario")
        return self.walk.at(path)


def _path_indices(text: str) -> list[int]:
    if not text:
        return []
    try:
        indices = [int(part) for part in text.split(".")]
    except ValueError:
        raise ViewError(f"a path is dot-separated event indices, got {text!r}") from None
    if any(i < 0 for i in indices):
        raise ViewError(f"event indices are not negative, got {text!r}")
    return indices


class Handler(BaseHTTPRequestHandler):
    explorer: Explorer  # set on the subclass made by make_server
    quiet = False
    server_version = "hotswarm-serve"

    def log_message(self, format: str, *args) -> None:
        if not self.quiet:
            sys.stderr.write(f"{self.address_string()} {format % args}\n")

    def do_GET(self) -> None:  # noqa: N802 (http.server's name)
        started = time.perf_counter()
        parts = urlsplit(self.path)
        route = unquote(parts.path)
        try:
            if route in ("/", "/index.html"):
                return self._static("index.html")
            if route.startswith("/static/"):
                return self._static(route[len("/static/"):])
            if route == "/api/sources":
                return self._json(self.explorer.index(), started)
            if route.startswith("/api/source/"):
                return self._json(self.explorer.view(route[len("/api/source/"):]), started)
            if route.startswith("/api/chart/"):
                return self._json(self.explorer.chart(route[len("/api/chart/"):]), started)
            if route.startswith("/api/trial/"):
                identifier, _, row = route[len("/api/trial/"):].partition("/")
                if not row.isdigit():
                    raise ViewError(f"a trial is /api/trial/SOURCE/ROW, got {route!r}")
                return self._json(self.explorer.trial(identifier, int(row)), started)
            if route == "/api/explore":
                path = parse_qs(parts.query).get("path", [""])[0]
                return self._json(self.explorer.explore(_path_indices(path)), started)
            self._error(HTTPStatus.NOT_FOUND, f"nothing is served at {route}")
        except LookupError as error:
            self._error(HTTPStatus.NOT_FOUND, str(error).strip("'\""))
        except ViewError as error:
            self._error(HTTPStatus.UNPROCESSABLE_ENTITY, str(error))
        except Exception as error:  # a bug of ours: shown to the user, logged, and the server keeps running
            traceback.print_exc(file=sys.stderr)
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"{type(error).__name__}: {error}")

    def _static(self, name: str) -> None:
        allowed = STATIC_FILES
        if name not in allowed:
            return self._error(HTTPStatus.NOT_FOUND, f"no static file {name!r}")
        body = allowed[name].read_bytes()
        self._send(HTTPStatus.OK, CONTENT_TYPES.get(allowed[name].suffix, "application/octet-stream"), body)

    def _json(self, document: dict, started: float) -> None:
        document = dict(document, server_ms=round((time.perf_counter() - started) * 1000, 1))
        self._send(HTTPStatus.OK, "application/json", json.dumps(document).encode())

    def _error(self, status: HTTPStatus, message: str) -> None:
        body = json.dumps({"error": message, "status": int(status)}).encode()
        self._send(status, "application/json", body)

    def _send(self, status: HTTPStatus, content_type: str, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def make_server(explorer: Explorer, host: str = "127.0.0.1", port: int = 8765, quiet: bool = False) -> ThreadingHTTPServer:
    """A server for `explorer` on host:port (port 0: a free one); call serve_forever() on it."""
    handler = type("ExplorerHandler", (Handler,), {"explorer": explorer, "quiet": quiet})
    server = ThreadingHTTPServer((host, port), handler)
    server.daemon_threads = True
    return server
