"""The repository stands alone: no pointer to material outside it, and every pointer into docs/ resolves.

A clone has no reading notes, paper folder or contract beside it; what users need is in docs/. Code,
README and tests point to ``docs/<file>.md#<section-anchor>``; the anchor is the heading as GitHub
renders it (lower case, punctuation dropped, spaces as hyphens).
"""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

# split so that this file does not mention them itself
OUTSIDE_REFERENCES = ("../" "shared", "physics" "-notes", "physics" " notes", "contract" ".md")
SKIP_DIRS = {".git", ".venv", "__pycache__", ".numba_cache", ".pytest_cache", ".ruff_cache", "node_modules"}

POINTER = re.compile(r"(?<![\w/.-])docs/([\w.-]+\.md)(?:#([\w-]+))?")
RELATIVE_LINK = re.compile(r"\]\((?!https?:|mailto:)([\w.-]*\.md)?(?:#([\w-]+))?\)")


def repository_files() -> list[Path]:
    """Tracked files (git ls-files), or every file outside caches and environments without git."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
        paths = [ROOT / p for p in out.decode().split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        paths = [p for p in ROOT.rglob("*")
                 if not SKIP_DIRS.intersection(p.relative_to(ROOT).parts) and ".egg-info" not in str(p)]
    return [p for p in paths if p.is_file()]


def text_of(path: Path) -> str | None:
    data = path.read_bytes()
    if b"\0" in data[:4096]:
        return None  # binary
    return data.decode("utf-8", errors="replace")


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"`|\*\*|__", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link shows its text
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Anchors of the headings outside fenced code blocks; repeated headings get -1, -2, ..."""
    seen: dict[str, int] = {}
    out = set()
    fence = None
    for line in path.read_text().splitlines():
        m = re.match(r"^\s*(`{3,}|~{3,})", line)
        if m:
            if fence is None:
                fence = m.group(1)[0]
            elif m.group(1)[0] == fence:
                fence = None
            continue
        if fence is not None:
            continue
        h = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if h:
            base = slug(h.group(1))
            n = seen.get(base, 0)
            seen[base] = n + 1
            out.add(base if n == 0 else f"{base}-{n}")
    return out


FILES = repository_files()
TEXTS = {p: t for p in FILES if (t := text_of(p)) is not None}


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_no_file_outside_docs_points_outside_the_repository():
    offenders = []
    for path, text in TEXTS.items():
        if rel(path).startswith("docs/"):
            continue
        for n, line in enumerate(text.splitlines(), 1):
            low = line.lower()
            offenders += [f"{rel(path)}:{n}: {word!r}" for word in OUTSIDE_REFERENCES if word in low]
    assert not offenders, "point to docs/ instead:\n" + "\n".join(offenders)


def _pointers():
    """(source, line, target file, anchor or None) of every docs/ pointer and every link inside docs/."""
    found = []
    for path, text in TEXTS.items():
        in_docs = rel(path).startswith("docs/") and path.suffix == ".md"
        for n, line in enumerate(text.splitlines(), 1):
            for m in POINTER.finditer(line):
                found.append((f"{rel(path)}:{n}", DOCS / m.group(1), m.group(2)))
            if in_docs:
                for m in RELATIVE_LINK.finditer(line):
                    target = path.parent / m.group(1) if m.group(1) else path
                    found.append((f"{rel(path)}:{n}", target, m.group(2)))
    return found


POINTERS = _pointers()


def test_the_core_and_the_readme_point_into_docs():
    sources = {src.split(":")[0] for src, _, _ in POINTERS}
    assert "README.md" in sources
    assert any(s.startswith("raildyn_core/") for s in sources)


@pytest.mark.parametrize("source, target, anchor", POINTERS,
                         ids=[f"{s}->{t.name}#{a or ''}" for s, t, a in POINTERS])
def test_pointer_resolves(source, target, anchor):
    assert target.is_file(), f"{source}: {rel(target)} does not exist"
    if anchor:
        known = anchors(target)
        assert anchor in known, f"{source}: no heading with anchor #{anchor} in {rel(target)}"


def test_slug_follows_github():
    assert slug("Equation 52 wheelset lateral stiffness") == "equation-52-wheelset-lateral-stiffness"
    assert slug("The 100 km/h, 0.46 Hz row") == "the-100-kmh-046-hz-row"
    assert slug("`raildyn submit` from scripts") == "raildyn-submit-from-scripts"
