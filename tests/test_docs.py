"""The documentation as a whole: docs/ stays small and holds no data files, the README's index
lists every page, every relative link (and anchor) resolves, and the generated reference is what
tools/docs_reference.py writes from the code now."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
MAX_DOCS_BYTES = 6 * 2**20  # docs/ in all
MAX_FILE_BYTES = 500 * 2**10  # any one file under docs/
# Databases (SQLite and its side files, Optuna journals) and stores (Zarr, netCDF/HDF5) belong in
# out/ or wherever their command writes them, never in the documentation.
DATA_SUFFIXES = (".db", ".sqlite", ".sqlite3", ".journal", ".db-wal", ".db-shm", ".db-journal",
                 ".nc", ".h5", ".hdf5", ".zarr")
SQLITE_MAGIC = b"SQLite format 3\x00"


def _files() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*") if p.is_file())


def _pages() -> list[Path]:
    return [*sorted(DOCS.rglob("*.md")), ROOT / "README.md", ROOT / "CHANGELOG.md",
            ROOT / "CONTRIBUTING.md"]


def test_docs_fit_in_six_megabytes():
    """docs/ in all stays under 6 MB (figures recompressed: tools/compress_images.py)."""
    total = sum(p.stat().st_size for p in _files())
    assert total < MAX_DOCS_BYTES, f"docs/ holds {total / 2**20:.2f} MB (limit 6 MB)"


def test_no_file_under_docs_is_over_500_kb():
    """Each file under docs/ is under 500 KB (a bigger figure or GIF is recompressed or cut)."""
    big = [f"{p.relative_to(ROOT)} ({p.stat().st_size // 1024} KB)" for p in _files()
           if p.stat().st_size >= MAX_FILE_BYTES]
    assert not big, f"files of 500 KB or more under docs/: {big}"


def test_docs_hold_no_database_and_no_store():
    """No database (by name or by SQLite's header) and no data store lies under docs/: each is
    rebuilt by its command (docs/how-to/rebuild-artefacts.md)."""
    found = [str(p.relative_to(ROOT)) for p in DOCS.rglob("*")
             if p.name.lower().endswith(DATA_SUFFIXES)]
    for p in _files():
        with p.open("rb") as fh:
            if fh.read(len(SQLITE_MAGIC)) == SQLITE_MAGIC:
                found.append(str(p.relative_to(ROOT)))
    assert not found, f"databases or stores under docs/: {sorted(set(found))}"


def _documentation_section(readme: str) -> str:
    start = readme.index("\n## Documentation")
    end = readme.find("\n## ", start + 1)
    return readme[start:] if end < 0 else readme[start:end]


_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
_INLINE_CODE = re.compile(r"`[^`\n]*`")


def _links(text: str) -> list[str]:
    """The targets of a markdown page's links and images, outside code."""
    text = _INLINE_CODE.sub("", _FENCE.sub("", text))
    return _LINK.findall(text)


def test_readme_index_lists_every_page_under_docs():
    """Every .md under docs/ is linked from the README's Documentation section, and nothing the
    section links is missing."""
    readme = (ROOT / "README.md").read_text()
    section = _documentation_section(readme)
    linked = {(ROOT / t.split("#")[0]).resolve() for t in _links(section)
              if not re.match(r"[a-z]+:", t) and t.split("#")[0]}
    pages = {p.resolve() for p in DOCS.rglob("*.md")}
    missing = sorted(str(p.relative_to(ROOT)) for p in pages - linked)
    assert not missing, f"pages under docs/ missing from the README's Documentation section: {missing}"


def _slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip())  # a link: its text
    text = re.sub(r"[^\w\- ]", "", text.lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = _FENCE.sub("", path.read_text())
    seen: dict[str, int] = {}
    out = set(re.findall(r"<a\s+(?:id|name)=\"([^\"]+)\"", text))
    for m in re.finditer(r"^#{1,6}\s+(.*?)\s*#*\s*$", text, re.M):
        base = _slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def test_relative_links_resolve():
    """Every relative link or image of the pages (docs/, README, CHANGELOG, CONTRIBUTING) names a
    file that exists, and an anchor into a page names one of its headings."""
    broken = []
    for page in _pages():
        if not page.is_file():
            continue
        for target in _links(page.read_text()):
            if re.match(r"[a-zA-Z][a-zA-Z0-9+.-]*:", target):  # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            where = f"{page.relative_to(ROOT)}: {target}"
            if not dest.exists():
                broken.append(f"{where} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                broken.append(f"{where} (no such heading)")
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_link_checker_sees_links_and_headings():
    """The checks above read what they should: a link in a list, an image, a link with an
    anchor (and none inside code), and GitHub's anchors of headings with code and punctuation."""
    text = "- [a](x.md#b-c) and ![i](img.png)\n`[no](skip.md)`\n```\n[no](skip2.md)\n```\n"
    assert _links(text) == ["x.md#b-c", "img.png"]
    assert _slug("Design search: `spinewalk optimize`") == "design-search-spinewalk-optimize"
    assert _slug("Tension-only cables, locked (laws)") == "tension-only-cables-locked-laws"


def _generator():
    spec = importlib.util.spec_from_file_location("docs_reference", ROOT / "tools/docs_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_reference_is_what_the_generator_writes_now():
    """docs/reference/ is exactly what tools/docs_reference.py generates from the code now (the
    parameters, the CLI's help, the API's docstrings, the file formats): no page drifted, none is
    missing, none is left over. Regenerate with `.venv/bin/python tools/docs_reference.py`."""
    pages = _generator().render()
    committed = {p.name: p.read_text() for p in (DOCS / "reference").glob("*.md")}
    assert sorted(committed) == sorted(pages), "pages in docs/reference/ differ from the generator's"
    stale = [name for name, text in pages.items() if committed[name] != text]
    assert not stale, (f"docs/reference/ pages out of date: {stale}; run "
                       f"`.venv/bin/python tools/docs_reference.py`")
