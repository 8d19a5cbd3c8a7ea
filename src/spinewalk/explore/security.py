"""What makes ``spinewalk explore`` safe to share: a token on every request, and a root directory
that the page cannot leave (docs/reliability.md, docs/explore.md).

**The token.** :class:`TokenAuth` is a Bokeh ``AuthProvider`` (the server's documented hook,
``pn.serve(..., auth_provider=...)``): Bokeh and Panel ask its ``get_user`` on every request
that reaches the app (the page, its websocket, autoload and metadata, Panel's own resources),
before the request is served. A request passes when it carries the token, as ``?token=...`` in
the URL, in the cookie set by the first such request, or as ``Authorization: token ...``; the
comparison is constant-time (``hmac.compare_digest``). Any other request gets 401 with no page:
``get_user`` raises ``HTTPError(401)`` at once rather than letting Tornado redirect to a login
page. A websocket is checked the same way during its handshake (Panel's ``WSHandler.prepare``
asks for the user before the upgrade), so an unauthenticated one is refused with 401 and never
opens. The cookie is ``HttpOnly`` and ``SameSite=Strict``, so another site's page cannot use it.

**The root.** :class:`Root` turns what the page types (a store path, a study's storage URL, a
``terrain_file``) into a real path under the root directory, or a :class:`ParameterError` naming
the field: paths are resolved (``os.path.realpath``: ``..`` and symlinks followed) before they are
compared with the resolved root, so no spelling leaves it. Studies open only from files that exist
under the root (``sqlite:///FILE`` read-only, with Optuna's table creation off, or
``journal:FILE``): no other database URL, and opening creates no file.
"""

from __future__ import annotations

import hmac
import os
import re
import secrets
import sqlite3
from pathlib import Path
from urllib.parse import quote

from ..model.params import ParameterError

LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
TOKEN_MIN_CHARS = 16
_TOKEN_CHARS = re.compile(r"[A-Za-z0-9_-]+\Z")  # URL-safe base64, what token_urlsafe makes
_SQLITE = "sqlite:///"
_JOURNAL = "journal:"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_PATH_MAX_CHARS = 4096


def is_local(host: str) -> bool:
    """Whether ``host`` is this machine only (no other machine can reach the server)."""
    return host in LOCAL_HOSTS


def new_token() -> str:
    """A fresh random token: 32 URL-safe characters (192 bits)."""
    return secrets.token_urlsafe(24)


def check_token(token: str, option: str = "--token") -> str:
    """``token`` if it can serve as one (at least 16 URL-safe characters), else ParameterError."""
    if not isinstance(token, str) or len(token) < TOKEN_MIN_CHARS or not _TOKEN_CHARS.match(token):
        shown = token if isinstance(token, str) and len(token) <= 64 else f"{str(token)[:64]}..."
        raise ParameterError(f"{option} needs at least {TOKEN_MIN_CHARS} characters from "
                             f"A-Z, a-z, 0-9, '-' and '_' (it goes into a URL), got {shown!r}")
    return token


def token_matches(given: str | None, token: str) -> bool:
    """Constant-time comparison of a presented token with the server's."""
    if not given:
        return False
    return hmac.compare_digest(given.encode("utf-8", "surrogateescape"), token.encode())


def _auth_classes():
    """The Bokeh/Tornado classes, imported only when a server is made (Panel's import cost)."""
    from bokeh.server.auth_provider import AuthProvider
    from tornado.web import HTTPError, RequestHandler

    class TokenRequired(RequestHandler):
        """Where Tornado would send an unauthenticated browser (never reached: get_user refuses
        first); 401 with one line, for anyone who opens it."""

        def get(self) -> None:
            self.set_status(401)
            self.set_header("Content-Type", "text/plain; charset=utf-8")
            self.finish("this spinewalk explore needs its token: open the URL it printed "
                        "(...?token=...)\n")

    class TokenAuth(AuthProvider):
        """Every request must present ``token`` (see the module doc); the cookie is named for
        the port, so that two explorers on one host keep theirs apart."""

        def __init__(self, token: str, port: int) -> None:
            self.token = check_token(token)
            self.cookie = f"spinewalk_token_{port}"
            super().__init__()

        @property
        def get_user(self):
            return self._user

        @property
        def login_url(self) -> str:
            return "/token-required"

        @property
        def login_handler(self):
            return TokenRequired

        def _user(self, handler) -> str:
            query = handler.get_query_argument("token", default=None)
            header = handler.request.headers.get("Authorization", "")
            scheme, _, value = header.partition(" ")
            if token_matches(query, self.token):
                if not handler.request.headers.get("Upgrade"):  # (a websocket sets none)
                    handler.set_cookie(self.cookie, self.token, httponly=True, samesite="Strict",
                                       path="/")
                return "spinewalk"
            if (token_matches(handler.get_cookie(self.cookie), self.token)
                    or (scheme.lower() == "token" and token_matches(value.strip(), self.token))):
                return "spinewalk"
            reason = "wrong token" if query or value else "token required"
            raise HTTPError(401, reason=f"{reason}: open the URL spinewalk explore printed")

    return TokenAuth


def token_auth(token: str, port: int):
    """The Bokeh ``auth_provider`` that requires ``token`` on every request."""
    return _auth_classes()(token, port)


class Root:
    """The directory the page may open stores and studies from (``--root``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(os.path.realpath(path))
        if not self.path.is_dir():
            raise ParameterError(f"--root {path}: not a directory")

    def resolve(self, text: str, field: str) -> Path:
        """The real path of ``text`` (relative paths are taken from the root); ParameterError
        naming ``field`` unless it lies inside the root."""
        if not isinstance(text, str) or not text.strip():
            raise ParameterError(f"{field}: give a path under {self.path}")
        text = text.strip()
        if "\x00" in text or len(text) > _PATH_MAX_CHARS:
            raise ParameterError(f"{field}: not a usable path ({_shorten(text)!r})")
        path = Path(text)
        try:
            real = Path(os.path.realpath(path if path.is_absolute() else self.path / path))
        except (OSError, ValueError):
            raise ParameterError(f"{field}: not a usable path ({_shorten(text)!r})") from None
        if not real.is_relative_to(self.path):
            raise ParameterError(f"{field} {_shorten(text)!r} is outside the explorer's root "
                                 f"{self.path} (spinewalk explore --root): only stores, "
                                 f"studies and terrain files under it can be opened")
        return real

    def existing_file(self, text: str, field: str) -> Path:
        real = self.resolve(text, field)
        if not real.is_file():
            what = "a directory" if real.is_dir() else "no such file"
            raise ParameterError(f"{field} {_shorten(text)!r}: {what} (give an existing file "
                                 f"under {self.path})")
        return real

    def study_storage(self, url: str, field: str = "storage URL"):
        """An Optuna storage that reads the study file ``url`` names, under the root:
        ``sqlite:///FILE`` (opened read-only, with Optuna's table creation off) or
        ``journal:FILE``; ParameterError naming ``field`` for anything else."""
        if not isinstance(url, str) or not url.strip():
            raise ParameterError(f"{field}: give sqlite:///FILE.db or journal:FILE under "
                                 f"{self.path}")
        url = url.strip()
        if url.startswith(_SQLITE):
            rest = url[len(_SQLITE):]
            if "?" in rest or rest in ("", ":memory:"):
                raise ParameterError(f"{field} {_shorten(url)!r}: give sqlite:///FILE.db, a file "
                                     f"(no options, no in-memory database)")
            path = self.existing_file(rest, field)
            try:
                with open(path, "rb") as f:
                    magic = f.read(len(_SQLITE_MAGIC))
            except OSError as err:
                raise ParameterError(f"{field} {_shorten(url)!r}: cannot read it "
                                     f"({err.strerror})") from None
            if magic != _SQLITE_MAGIC:
                raise ParameterError(f"{field} {_shorten(url)!r}: not an SQLite database")
            try:
                return _read_only_sqlite(path)
            except Exception as err:  # noqa: BLE001 - SQLAlchemy's errors: no study tables, ...
                first = (str(err).strip().splitlines() or [type(err).__name__])[0]
                raise ParameterError(f"{field} {_shorten(url)!r}: holds no Optuna study "
                                     f"({_shorten(first)})") from None
        if url.startswith(_JOURNAL):
            path = self.existing_file(url[len(_JOURNAL):], field)
            import optuna

            try:
                return optuna.storages.JournalStorage(
                    optuna.storages.journal.JournalFileBackend(str(path)))
            except Exception as err:  # noqa: BLE001 - a file that is not a journal: a message
                raise ParameterError(f"{field} {_shorten(url)!r}: not an Optuna journal "
                                     f"({type(err).__name__})") from None
        raise ParameterError(f"{field} {_shorten(url)!r}: the explorer opens only "
                             f"sqlite:///FILE or journal:FILE under {self.path} (no other "
                             f"database URLs)")


def _read_only_sqlite(path: Path):
    """Optuna's RDBStorage on an SQLite file opened read-only (``mode=ro``): it neither creates
    the file nor writes to it (a file that holds no study is an error, not a new study).

    A study file is in write-ahead-log mode (spinewalk.search.storage). While a writer has it
    open, its ``-wal`` and ``-shm`` files exist and a read-only connection reads through them;
    when none exists no process is writing, and the file is read as ``immutable`` (no locks,
    no log): a read-only connection would otherwise create both files beside it."""
    from optuna.storages import RDBStorage

    live = os.path.exists(f"{path}-wal") and os.path.exists(f"{path}-shm")
    uri = f"file:{quote(str(path))}?mode=ro" + ("" if live else "&immutable=1")

    def connect():
        return sqlite3.connect(uri, uri=True, check_same_thread=False)

    return RDBStorage("sqlite://", engine_kwargs={"creator": connect},
                      skip_table_creation=True, skip_compatibility_check=True)


def _shorten(text: str, n: int = 120) -> str:
    return text if len(text) <= n else f"{text[:n]}..."


__all__ = ["LOCAL_HOSTS", "Root", "check_token", "is_local", "new_token", "token_auth",
           "token_matches"]
