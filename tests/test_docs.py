"""The documentation: it builds with warnings as errors, its links resolve inside the repository, the
code's references to it name existing files and sections, and the command reference lists every
command and flag the CLI has."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from markdown.extensions.toc import slugify

from dynshape.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
MARKDOWN = [ROOT / "README.md", *PAGES]

_FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*#*\s*$", re.M)


def _prose(text: str) -> str:
    """Markdown without its code blocks and code spans (links there are not links)."""
    return _CODE.sub("", _FENCE.sub("", text))


def _anchors(page: Path) -> set[str]:
    """The heading ids mkdocs gives ``page`` (the toc extension's slugify, duplicates numbered)."""
    seen: dict[str, int] = {}
    ids = set()
    for _, title in _HEADING.findall(_FENCE.sub("", page.read_text(encoding="utf-8"))):
        slug = slugify(re.sub(r"[`*_]", "", title), "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        ids.add(slug if n == 0 else f"{slug}_{n}")
    return ids


def _design_sections() -> set[int]:
    text = (DOCS / "design.md").read_text(encoding="utf-8")
    return {int(n) for n in re.findall(r"^## (\d+)\. ", text, re.M)}


def test_mkdocs_builds_strict(tmp_path):
    """``mkdocs build --strict``: every warning (a broken link, a docstring mkdocstrings cannot
    parse, a page missing from the nav) is an error."""
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(ROOT / "mkdocs.yml"),
         "--site-dir", str(tmp_path / "site")],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (tmp_path / "site" / "design" / "index.html").is_file()
    api = (tmp_path / "site" / "api" / "planning" / "index.html").read_text(encoding="utf-8")
    assert 'id="dynshape.planning.plan_hit"' in api  # the API reference really holds the docstrings


@pytest.mark.parametrize("page", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve_inside_the_repository(page):
    bad = []
    for target in _LINK.findall(_prose(page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.is_relative_to(ROOT):
            bad.append(f"{target}: outside the repository")
        elif not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            bad.append(f"{target}: no heading '#{anchor}' in {dest.relative_to(ROOT)}")
    assert not bad, f"{page.relative_to(ROOT)}: " + "; ".join(bad)


def test_design_keeps_the_eight_numbered_sections():
    """The code cites design sections by number (docs/design.md §N): 1 to 8, in order."""
    text = (DOCS / "design.md").read_text(encoding="utf-8")
    assert [int(n) for n in re.findall(r"^## (\d+)\. ", text, re.M)] == list(range(1, 9))


_CITE = re.compile(r"(?:docs/design\.md|DESIGN(?:\.md)?)\s*(?:§|section )\s*(\d+)(?:\s*-\s*(\d+))?")


def _source_files() -> list[Path]:
    return sorted(p for p in (ROOT / "src").rglob("*") if p.suffix in (".py", ".urdf") and p.is_file())


def test_references_to_docs_in_src_resolve():
    """Every ``docs/...`` path named in src exists, and every ``docs/design.md §N`` (and the older
    ``DESIGN §N`` / ``DESIGN.md section N``, which map one to one) names an existing section."""
    sections = _design_sections()
    bad = []
    for src in _source_files():
        text = src.read_text(encoding="utf-8")
        where = src.relative_to(ROOT)
        for path in re.findall(r"\bdocs/([\w./-]*[\w/])", text):
            if not (DOCS / path).exists():
                bad.append(f"{where}: docs/{path} does not exist")
        for first, last in _CITE.findall(text):
            for n in range(int(first), int(last or first) + 1):
                if n not in sections:
                    bad.append(f"{where}: design §{n} does not exist")
    assert not bad, "\n".join(bad)


def test_nothing_in_the_code_points_outside_the_repository():
    """No module, test, benchmark or example cites the old design notes outside the repository."""
    code = [p for folder in ("src", "tests", "benchmarks", "examples") for p in (ROOT / folder).rglob("*")
            if p.suffix in (".py", ".urdf") and p.is_file() and p != Path(__file__).resolve()]
    old = [f"{p.relative_to(ROOT)}: {m}" for p in code
           for m in re.findall(r"DESIGN\.md|DESIGN\s*(?:§|section)\s*\d+|shared folder|\.\./shared",
                               p.read_text(encoding="utf-8"))]
    assert not old, "\n".join(old)


@pytest.mark.parametrize("page", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_docs_do_not_point_outside_the_repository(page):
    text = page.read_text(encoding="utf-8")
    for outside in ("shared folder", "/work/", "DESIGN.md", "../shared"):
        assert outside not in text, f"{page.relative_to(ROOT)} mentions '{outside}'"


def _help(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--help"])
    assert exit_.value.code == 0
    return capsys.readouterr().out


def _commands(capsys) -> list[str]:
    """The subcommands ``dynshape --help`` lists (lines that start with a lower-case word)."""
    return re.findall(r"^ {2,6}([a-z][\w-]*)(?: {2,}|$)", _help(capsys), re.M)


def test_cli_reference_lists_every_command_and_flag(capsys):
    """docs/cli.md has a section per command, naming each of its flags (there or among the shared
    option groups), and README shows every command."""
    page = (DOCS / "cli.md").read_text(encoding="utf-8")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    shared = page.split("\n## `dynshape", 1)[0]
    commands = _commands(capsys)
    assert {"reproduce", "plan", "predict", "animate", "study", "map"} <= set(commands), commands
    missing = []
    for cmd in commands:
        match = re.search(rf"^## `dynshape {cmd}\b.*?(?=^## |\Z)", page, re.S | re.M)
        if match is None:
            missing.append(f"no section '## `dynshape {cmd}`'")
            continue
        if f"dynshape {cmd}" not in readme:
            missing.append(f"README never shows 'dynshape {cmd}'")
        section = match.group(0)
        flags = set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", _help(capsys, cmd))) - {"--help"}
        for flag in sorted(flags):
            if f"`{flag}" not in section and f"`{flag}" not in shared:
                missing.append(f"dynshape {cmd}: {flag} is not in docs/cli.md")
    assert not missing, "\n".join(missing)


def test_readme_names_the_examples_and_the_docs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for example in sorted((ROOT / "examples").glob("*.py")):
        assert f"examples/{example.name}" in readme, f"README never names examples/{example.name}"
    assert "mkdocs serve" in readme and "docs/design.md" in readme
