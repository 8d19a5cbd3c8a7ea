"""``spinewalk explore`` safe to share: the token on every request (real HTTP requests and a
websocket handshake against a server started here), the root directory the page cannot leave
(a pure function, fuzzed with hypothesis against an independent model of path resolution), the
study URLs it accepts (existing files under the root, opened without writing), and the command
line's refusals (docs/reliability.md)."""

from __future__ import annotations

import hashlib
import http.client
import os
import re
import socket
import sqlite3
import string
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from helpers import budget
from spinewalk.cli import app
from spinewalk.explore.security import Root, check_token, new_token, token_matches
from spinewalk.model.params import ParameterError

TOKEN = "s3cret-Token_for-the-tests-0123"
PAGE_TIMEOUT_S = 240.0  # the first page runs the default design in the worker (a cold numba
# cache compiles the kernel first: ~20 s, more on a loaded machine)
FUZZ = settings(max_examples=budget(300), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


# ---- the root: a pure function, against an independent model ------------------------------------


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """root/ with sub/deep/, a symlink 'in' -> root/sub, a symlink 'out' -> a directory beside
    the root, 'loop' -> root itself; and the outside directory."""
    base = tmp_path_factory.mktemp("rooted")
    root, outside = base / "root", base / "outside"
    (root / "sub" / "deep").mkdir(parents=True)
    outside.mkdir()
    (outside / "secret.txt").write_text("not yours")
    (root / "in").symlink_to(root / "sub")
    (root / "out").symlink_to(outside)
    (root / "loop").symlink_to(root)
    links = {"in": root / "sub", "out": outside, "loop": root}
    return root, outside, links


def model_resolve(root: Path, parts: list[str], links: dict[str, Path]) -> Path:
    """Where the components ``parts``, taken from the root, lead: '.' stays, '..' goes up, a name
    that is one of the root's symlinks (only at the root) jumps to its target, another name goes
    down (the model of POSIX resolution the check must agree with, written without realpath)."""
    here = root
    for part in parts:
        if part in ("", "."):
            continue
        if part == "..":
            here = here.parent
        elif here == root and part in links:
            here = links[part]
        else:
            here = here / part
    return here


COMPONENTS = st.sampled_from(["..", ".", "sub", "deep", "in", "out", "loop", "x", ""])


@FUZZ
@given(parts=st.lists(COMPONENTS, max_size=8))
def test_a_path_opens_only_when_it_resolves_under_the_root(tree, parts):
    """Any relative path of '..', '.', names and symlinks (in, out, loop) is accepted exactly when
    the model of resolution ends under the root, and then it is that real path; otherwise one
    ParameterError naming the field and the root."""
    root, _, links = tree
    text = "./" + "/".join(parts)  # (relative: a leading empty part makes no absolute path)
    expected = model_resolve(root, parts, links)
    inside = expected == root or root in expected.parents
    if inside:
        assert Root(root).resolve(text, "store path") == expected
    else:
        with pytest.raises(ParameterError, match=r"store path .* outside the explorer's root"):
            Root(root).resolve(text, "store path")


@FUZZ
@given(text=st.text(max_size=300))
def test_any_text_is_a_path_under_the_root_or_one_message(tree, text):
    """Arbitrary text (NUL bytes, control characters, absolute paths, '~') never raises anything
    but ParameterError, and what it accepts lies under the root."""
    root, _, _ = tree
    try:
        got = Root(root).resolve(text, "store path")
    except ParameterError as err:
        assert str(err).startswith("store path")
    else:
        assert got == root or root in got.parents


def test_absolute_paths_and_symlinks_out_are_refused(tree):
    """An absolute path elsewhere, one through the 'out' symlink and a '..' walk out are refused;
    an absolute path inside and a symlink inside are accepted as their real paths."""
    root, outside, _ = tree
    r = Root(root)
    for text in (str(outside / "secret.txt"), "out/secret.txt", "../outside/secret.txt",
                 "sub/../../outside", "/etc/passwd", "loop/../outside"):
        with pytest.raises(ParameterError, match="outside the explorer's root"):
            r.resolve(text, "store path")
    assert r.resolve(str(root / "sub"), "store path") == root / "sub"
    assert r.resolve("in/deep", "store path") == root / "sub" / "deep"
    with pytest.raises(ParameterError, match="not a directory"):
        Root(outside / "secret.txt")


# ---- study URLs: files under the root, opened without writing ------------------------------------


def _listing(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file()
            else "dir" for p in sorted(root.rglob("*"))}


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """root/ with a real Optuna study in SQLite (3 trials) and in a journal file, an SQLite file
    that holds no study, and a text file."""
    import optuna

    from spinewalk.search.storage import open_storage, release

    root = tmp_path_factory.mktemp("studies")
    for url in (f"sqlite:///{root / 'study.db'}", f"journal:{root / 'study.log'}"):
        storage = open_storage(url)
        study = optuna.create_study(study_name="s", storage=storage)
        for x in (1.0, 2.0, 3.0):
            study.enqueue_trial({"x": x})
        study.optimize(lambda t: t.suggest_float("x", 0, 5) ** 2, n_trials=3)
        release(storage)
    con = sqlite3.connect(root / "other.db")
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    (root / "notes.txt").write_text("hello")
    return root


@pytest.mark.parametrize("url", ["sqlite:///study.db", "journal:study.log"])
def test_a_study_under_the_root_opens_and_nothing_is_written(studies, url):
    """Both kinds of study file open (relative to the root) and show their 3 trials; the root's
    files are byte for byte the same afterwards and no file was added."""
    from spinewalk.explore.rooted import RootedTrialsView

    before = _listing(studies)
    view = RootedTrialsView(lambda params, what: None, Root(studies))
    view.open(url, "s")
    assert [t["values"][0] for t in view.trials] == [1.0, 4.0, 9.0]
    assert "3 complete trials" in view.message.object
    assert _listing(studies) == before


BAD_URLS = ["sqlite:///missing.db", "sqlite:///other.db", "sqlite:///notes.txt", "sqlite://",
            "sqlite:///:memory:", "sqlite:///study.db?mode=rwc", "journal:missing.log",
            "journal:notes.txt", "postgresql://user@10.0.0.1/db", "mysql+pymysql://h/db",
            "sqlite:////etc/passwd", "journal:../x.log", "journal:/etc/hostname", "study.db", ""]


@pytest.mark.parametrize("url", BAD_URLS)
def test_other_storage_urls_are_refused_without_touching_a_file(studies, url):
    """A missing file, an SQLite file without a study, a non-database, an in-memory or option-
    carrying URL, another database server, a path outside the root: one message in the panel
    naming the field (or the URL, for a text file read as an empty journal), and the root's
    files unchanged (nothing created, nothing written)."""
    from spinewalk.explore.rooted import RootedTrialsView

    before = _listing(studies)
    view = RootedTrialsView(lambda params, what: None, Root(studies))
    view.open(url, "s")
    assert view.trials == []
    text = view.message.object
    assert "color:#b00020" in text
    assert "storage URL" in text or (url and f"in {url}:" in text), text  # names the field
    assert "Traceback" not in text
    assert _listing(studies) == before


@FUZZ
@given(url=st.one_of(st.text(max_size=200),
                     st.builds("{}{}".format, st.sampled_from(["sqlite:///", "journal:",
                                                               "sqlite://", "postgresql://"]),
                               st.text(max_size=100))))
def test_any_storage_url_is_a_study_or_one_message(studies, url):
    """Any text typed as the storage URL is either a study file under the root or one
    ParameterError naming the field; never another exception, never a new file."""
    before = set(os.listdir(studies))
    try:
        storage = Root(studies).study_storage(url, "storage URL")
    except ParameterError as err:
        assert str(err).startswith("storage URL")
    else:
        getattr(storage, "engine", None) and storage.engine.dispose()
    assert set(os.listdir(studies)) == before


def test_store_paths_typed_on_the_page(tmp_path, studies):
    """A store path typed on the page outside the root is refused in the panel (nothing added to
    the menu); one under the root that is not a store gets the store's own message."""
    from spinewalk.explore.rooted import RootedSweepView

    view = RootedSweepView([], lambda params, what: None, Root(studies))
    view.other.value = str(tmp_path)
    assert "outside the explorer's root" in view.message.object
    assert view.path.options == []
    view.other.value = "notes.txt"
    assert "not a spinewalk sweep store" in view.message.object


# ---- the token, over real HTTP -----------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The explorer on 127.0.0.1 with the token TOKEN (a worker with a 5 s limit)."""
    from spinewalk.explore import Runner, serve

    runner = Runner(timeout_s=5.0)
    port = _free_port()
    root = tmp_path_factory.mktemp("served")
    thread = serve([], port=port, host="127.0.0.1", show=False, threaded=True, runner=runner,
                   token=TOKEN, root=str(root))
    deadline = time.time() + 60
    while time.time() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.1)
    yield port
    thread.stop()
    runner.close()


def request(port: int, path: str, headers: dict | None = None) -> tuple[int, dict, bytes]:
    con = http.client.HTTPConnection("127.0.0.1", port, timeout=PAGE_TIMEOUT_S)
    try:
        con.request("GET", path, headers=headers or {})
        resp = con.getresponse()
        return resp.status, {k.lower(): v for k, v in resp.getheaders()}, resp.read()
    finally:
        con.close()


def handshake(port: int, headers: dict | None = None) -> int:
    """The status of a websocket upgrade of the app's /ws (101: accepted)."""
    base = {"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
            "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Origin": f"http://127.0.0.1:{port}"}
    con = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        con.request("GET", "/ws", headers={**base, **(headers or {})})
        return con.getresponse().status
    finally:
        con.close()


APP_PATHS = ["/", "/ws", "/autoload.js?bokeh-autoload-element=x", "/metadata",
             "/?token=", "/?token=" + TOKEN[:-1], "/?token=" + TOKEN + "x",
             "/?token=" + TOKEN.upper()]


@pytest.mark.parametrize("path", APP_PATHS)
def test_no_page_without_the_token(server, path):
    """The page, its websocket route, autoload and metadata answer 401 with no page (no Bokeh
    document, no script) to a request without the token or with a wrong one (one character
    short or long, another case): no redirect, no cookie."""
    status, headers, body = request(server, path)
    assert status == 401
    assert "set-cookie" not in headers and "location" not in headers
    assert b"Bokeh" not in body and b"<script" not in body and len(body) < 400


def test_the_token_opens_the_page_and_its_cookie_keeps_it_open(server):
    """?token= gives the page (with its Bokeh document) and an HttpOnly, SameSite=Strict cookie;
    that cookie alone, and an 'Authorization: token' header, open the page again; a wrong cookie
    does not."""
    status, headers, body = request(server, f"/?token={TOKEN}")
    assert status == 200 and b"Bokeh" in body and b"spinewalk explore" in body
    cookie = headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    name_value = cookie.split(";")[0]
    assert name_value == f"spinewalk_token_{server}={TOKEN}"
    status, _, body = request(server, "/", {"Cookie": name_value})
    assert status == 200 and b"Bokeh" in body
    status, _, _ = request(server, "/", {"Authorization": f"token {TOKEN}"})
    assert status == 200
    status, _, _ = request(server, "/", {"Cookie": f"spinewalk_token_{server}=nope"})
    assert status == 401


def test_the_websocket_is_refused_without_the_token(server):
    """The websocket handshake is refused (401, never 101 Switching Protocols) without the token
    or with a wrong cookie, and accepted with the page's session token and the cookie (so the
    refusal is the token's doing, not a malformed request's)."""
    assert handshake(server) == 401
    assert handshake(server, {"Cookie": f"spinewalk_token_{server}=wrong-wrong-wrong"}) == 401
    _, _, body = request(server, f"/?token={TOKEN}")
    session = re.search(rb'"token":\s*"([^"]+)"', body) or re.search(rb"token=([\w.-]+)", body)
    assert session, "the page carries its Bokeh session token"
    assert handshake(server, {"Cookie": f"spinewalk_token_{server}={TOKEN}",
                              "Sec-WebSocket-Protocol": "bokeh, " + session.group(1).decode()}
                     ) == 101


@settings(max_examples=budget(150), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=st.sampled_from(["/", "/ws", "/metadata", "/autoload.js", "/token-required"]),
       query=st.one_of(st.none(), st.text(max_size=60)),
       cookie=st.one_of(st.none(), st.text(alphabet=string.printable.strip(";\r\n\x0b\x0c"),
                                           max_size=60)),
       header=st.one_of(st.none(), st.builds("{} {}".format, st.sampled_from(
           ["token", "Token", "Bearer", "Basic", ""]), st.text(alphabet=string.printable.strip(
               "\r\n\x0b\x0c"), max_size=60))))
def test_any_request_without_the_token_is_refused(server, path, query, cookie, header):
    """Any token in the URL (any text, URL-encoded), any cookie value and any Authorization
    header other than the token's get 401 and no page from every app route; never a server
    error. (150 requests.)"""
    from urllib.parse import quote

    target = path + ("" if query is None else f"?token={quote(query)}")
    headers = {}
    if cookie is not None:
        headers["Cookie"] = f"spinewalk_token_{server}={cookie}"
    if header is not None:
        headers["Authorization"] = header
    assert TOKEN not in (query, cookie) and header not in (f"token {TOKEN}", f"Token {TOKEN}")
    status, _, body = request(server, target, headers)
    assert status == 401 and b"Bokeh" not in body, (target, headers, status)


def test_token_rules():
    """A new token is 32 URL-safe characters, different each time; a --token needs 16 of them;
    the comparison is exact."""
    tokens = {new_token() for _ in range(50)}
    assert len(tokens) == 50
    assert all(len(t) == 32 and set(t) <= set(string.ascii_letters + string.digits + "-_")
               for t in tokens)
    assert check_token("a" * 16) == "a" * 16
    for bad in ("a" * 15, "has space in it!!", "é" * 20, "x/y?z=" * 4, ""):
        with pytest.raises(ParameterError, match="--token needs at least 16"):
            check_token(bad)
    assert token_matches(TOKEN, TOKEN)
    assert not token_matches(TOKEN[:-1], TOKEN) and not token_matches(None, TOKEN)
    assert not token_matches("\udcff" * 5, TOKEN)


# ---- the command line -----------------------------------------------------------------------------


def test_a_network_host_without_a_token_is_refused():
    """--no-token with a host other than localhost, a short --token, --token with --no-token, and
    serve() on a network host without a token: one line, exit 2, before anything is served."""
    from spinewalk.explore import serve

    for args, words in ((["--host", "0.0.0.0", "--no-token"], "--no-token is only for localhost"),
                        (["--token", "short"], "--token needs at least 16"),
                        (["--token", TOKEN, "--no-token"], "exclude each other"),
                        (["--root", "/no/such/dir"], "--root /no/such/dir: not a directory")):
        result = CliRunner().invoke(app, ["explore", "--no-browser", *args])
        assert result.exit_code == 2, result.output
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], lines
    with pytest.raises(ParameterError, match="needs a token"):
        serve([], host="0.0.0.0", show=False, token=None)


def test_the_command_prints_a_new_token_and_serves_with_it(monkeypatch, tmp_path):
    """Without --token the command makes a random one, prints the URL holding it on stderr and
    serves with that token and the --root; with --no-token on localhost there is none; the
    environment variable SPINEWALK_TOKEN sets it."""
    import spinewalk.explore.app as explore_app

    calls = []

    def fake_serve(stores, **kwargs):
        calls.append(kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(explore_app, "serve", fake_serve)
    result = CliRunner().invoke(app, ["explore", "--no-browser", "--host", "0.0.0.0",
                                      "--port", "5999", "--root", str(tmp_path)])
    assert result.exit_code == 130, result.output
    token = calls[0]["token"]
    assert len(token) >= 16 and re.fullmatch(r"[\w-]+", token)
    assert f"http://0.0.0.0:5999/?token={token}" in result.output
    assert calls[0]["root"] == str(tmp_path) and calls[0]["host"] == "0.0.0.0"
    result = CliRunner().invoke(app, ["explore", "--no-browser", "--no-token"])
    assert calls[1]["token"] is None and "token=" not in result.output
    result = CliRunner().invoke(app, ["explore", "--no-browser"], env={"SPINEWALK_TOKEN": TOKEN})
    assert calls[2]["token"] == TOKEN


def test_the_printed_url_opens_the_served_page(tmp_path):
    """``spinewalk explore`` run as a user runs it prints one address with its token on stderr;
    that address gives the page, the bare address 401; Ctrl-C stops it (exit code 130)."""
    import signal
    import subprocess
    import sys

    port = _free_port()
    script = Path(sys.executable).with_name("spinewalk")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "spinewalk.cli"]
    proc = subprocess.Popen([*cmd, "explore", "--no-browser", "--host", "127.0.0.1",
                             "--port", str(port), "--root", str(tmp_path)],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        line = proc.stderr.readline()
        found = re.search(r"http://(localhost|127\.0\.0\.1):(\d+)/\?token=([\w-]+)", line)
        assert found and int(found.group(2)) == port, line
        token = found.group(3)
        assert len(token) == 32
        deadline = time.time() + 60
        while time.time() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        assert request(port, "/")[0] == 401
        status, _, body = request(port, f"/?token={token}")
        assert status == 200 and b"Bokeh" in body
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# ---- the page in a real browser, with the token ----------------------------------------------------


@pytest.mark.browser
def test_the_page_works_in_a_browser_with_the_token(server):
    """Headless chromium opened on the token URL shows the design's summary (the websocket
    connected with the cookie); the same URL without the token shows no app."""
    playwright_api = pytest.importorskip("playwright.sync_api")
    import shutil

    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    with playwright_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            context = browser.new_context()
            page = context.new_page()
            response = page.goto(f"http://127.0.0.1:{server}/")
            assert response.status == 401 and page.locator(".sw-summary-pane").count() == 0
            page.goto(f"http://127.0.0.1:{server}/?token={TOKEN}")
            page.wait_for_selector("td.sw-value[data-key=speed_mps]",
                                   timeout=1000 * PAGE_TIMEOUT_S)
            page.goto(f"http://127.0.0.1:{server}/")  # the cookie, no token in the URL
            page.wait_for_selector("td.sw-value[data-key=speed_mps]",
                                   timeout=1000 * PAGE_TIMEOUT_S)
        finally:
            browser.close()
