"""The repository stands alone: nothing in it cites a document a user who clones it does not get,
no path in it leads out of it, and every section it cites in its own docs exists.

These read the files git tracks (plus new, unignored ones), so they run in any clone.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from e2e_support import ROOT

# Team-internal documents that are not part of the product, and paths that leave the repository
# (spelled in pieces so that this file does not match itself).
_INTERNAL = [("model", "-spec"), ("metrics", "-spec"), ("stack", "-notes"), ("rl", "-notes"),
             ("design", r"\.md"), ("style", r"\.md"), ("paper", r"\.md")]
FORBIDDEN = re.compile(
    "|".join(a + b for a, b in _INTERNAL)
    + r"|\.\./" + "shared" + r"|" + "shared" + r"/(?:docs|fixtures)|/" + "work/"
    + r"|(?<![A-Za-z_.-])[Ss]pec §",  # a bare section sign after "spec": which document?
    re.IGNORECASE,
)
# A relative path that climbs with "../" (in code, docs or scripts).
CLIMB = re.compile(r"(?:\.\./)+[A-Za-z0-9_.*{}$-]*")
CITATION = re.compile(r"docs/(model|metrics)\.md(?:`|\))?((?:[ ,;/–-]*(?:and |or )?§\s?\d+(?:\.\d+)*)+)")
SECTION = re.compile(r"§\s?(\d+(?:\.\d+)*)")
BINARY_SUFFIXES = {".png", ".gif", ".mp4", ".zip", ".lock", ".pyc"}


def tracked_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    files = []
    for name in out.splitlines():
        path = ROOT / name
        if path.suffix in BINARY_SUFFIXES or not path.is_file():
            continue
        if name.startswith("tests/fixtures/") and path.suffix == ".json":
            continue  # data only
        files.append(path)
    return files


def text_of(path: Path) -> str | None:
    try:
        return path.read_text()
    except UnicodeDecodeError:
        return None


def test_nothing_cites_a_document_outside_the_repository() -> None:
    hits = []
    for path in tracked_files():
        text = text_of(path)
        if text is None:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if FORBIDDEN.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not hits, "cite docs/model.md §N or docs/metrics.md §N instead:\n" + "\n".join(hits)


def test_no_relative_path_leaves_the_repository() -> None:
    """A "../" path may climb at most as far as the repository root from the file that holds it
    (or from its crate or package root, for paths built from CARGO_MANIFEST_DIR)."""
    hits = []
    for path in tracked_files():
        text = text_of(path)
        if text is None:
            continue
        depth = len(path.relative_to(ROOT).parts) - 1
        for n, line in enumerate(text.splitlines(), 1):
            for m in CLIMB.finditer(line):
                if m.group(0).count("../") > depth:
                    hits.append(f"{path.relative_to(ROOT)}:{n}: {m.group(0)}")
    assert not hits, "paths that leave the repository:\n" + "\n".join(hits)


def headings(doc: Path) -> set[str]:
    """The section numbers of a doc's numbered headings (`## 2. Title`, `### 2.1 Title`)."""
    found = set()
    for line in doc.read_text().splitlines():
        m = re.match(r"#{2,4}\s+(\d+(?:\.\d+)*)\.?\s", line)
        if m:
            found.add(m.group(1))
    return found


@pytest.mark.parametrize("doc", ["model", "metrics"])
def test_the_docs_exist_with_numbered_sections(doc: str) -> None:
    sections = headings(ROOT / "docs" / f"{doc}.md")
    assert {"1", "2", "3"} <= sections, sorted(sections)


def test_every_cited_section_exists() -> None:
    known = {doc: headings(ROOT / "docs" / f"{doc}.md") for doc in ("model", "metrics")}
    missing, cited = [], 0
    for path in tracked_files():
        text = text_of(path)
        if text is None:
            continue
        # Join wrapped comment lines so "docs/metrics.md\n/// §2.3" is one citation.
        flat = re.sub(r"\n\s*(?://[/!]?|#|\*)?\s*", " ", text)
        for m in CITATION.finditer(flat):
            for sec in SECTION.findall(m.group(2)):
                cited += 1
                if sec not in known[m.group(1)]:
                    missing.append(f"{path.relative_to(ROOT)}: docs/{m.group(1)}.md §{sec}")
    assert cited > 100, f"only {cited} citations found: is the pattern still right?"
    assert not missing, "cited sections that do not exist:\n" + "\n".join(sorted(set(missing)))
