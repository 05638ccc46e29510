"""The repository's references into docs/ resolve, and the docs sources are complete.

(The Sphinx build itself, with warnings as errors, runs in .ci/run.)"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUFFIXES = {".py", ".md", ".toml", ".yml", ".yaml", ".cfg", ".txt"}
SKIP = {".git", ".venv", ".venv-ci", "_build", "node_modules", "results", "runs"}
REF = re.compile(r"docs/([A-Za-z0-9_/-]+\.md)")


def _skipped(parts: tuple[str, ...]) -> bool:
    """Build output, caches and any virtualenv (.venv, .venv-ci, .venv-ci-rllib, ...)."""
    return bool(SKIP & set(parts)) or any(x.startswith(".venv") for x in parts)


def _files():
    for p in ROOT.rglob("*"):
        if p.suffix in SUFFIXES and p.is_file() and not _skipped(p.relative_to(ROOT).parts):
            yield p


def test_every_docs_page_referenced_in_the_repo_exists():
    missing = {}
    for p in _files():
        for page in REF.findall(p.read_text(encoding="utf-8", errors="replace")):
            if not (ROOT / "docs" / page).is_file():
                missing.setdefault(page, []).append(str(p.relative_to(ROOT)))
    assert not missing, missing


def test_every_docs_page_is_in_a_toctree():
    pages = {
        str(p.relative_to(ROOT / "docs").with_suffix(""))
        for p in (ROOT / "docs").rglob("*.md")
        if "_build" not in p.parts
    }
    listed = set()
    for p in (ROOT / "docs").rglob("*.md"):
        for block in re.findall(r"```\{toctree\}(.*?)```", p.read_text(encoding="utf-8"), re.S):
            base = p.parent.relative_to(ROOT / "docs")
            for line in block.splitlines():
                line = line.strip()
                if line and not line.startswith(":"):
                    listed.add(str(base / line).lstrip("./") if str(base) != "." else line)
    assert pages - {"index"} <= listed, sorted(pages - {"index"} - listed)
