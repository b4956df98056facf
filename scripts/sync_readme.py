#!/usr/bin/env python3
"""Rewrites the quoted blocks of the README and the book (docs/src) from the
generated files they quote.

A block is the text between `<!-- include: PATH [table N | block N] -->` and
`<!-- end include -->`: the whole file, its N-th Markdown table (a run of lines
starting with `|`), or its N-th block (text between blank lines), trimmed.
`tests/readme.rs` checks the same selection; run this after regenerating the
files (`python3 scripts/sync_readme.py`), then review the diff.
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
MARK = re.compile(r"<!-- include: (\S+)(?: (table|block) (\d+))? -->")
END = "<!-- end include -->"


def tables(text):
    out, cur = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            cur.append(line)
        elif cur:
            out.append("\n".join(cur))
            cur = []
    if cur:
        out.append("\n".join(cur))
    return out


def blocks(text):
    return [b.strip("\n") for b in re.split(r"\n\s*\n", text) if b.strip()]


def select(path, kind, n):
    text = (ROOT / path).read_text()
    if kind is None:
        return text.rstrip()
    parts = tables(text) if kind == "table" else blocks(text)
    if not 1 <= int(n) <= len(parts):
        sys.exit(f"{path} has no {kind} {n} (it has {len(parts)})")
    return parts[int(n) - 1].rstrip()


def pages():
    """The book's pages first (the README quotes one of them), then the README."""
    return sorted((ROOT / "docs" / "src").rglob("*.md")) + [ROOT / "README.md"]


def sync(readme):
    lines = readme.read_text().split("\n")
    out, i = [], 0
    while i < len(lines):
        out.append(lines[i])
        m = MARK.fullmatch(lines[i].strip())
        if m:
            j = i + 1
            while j < len(lines) and lines[j].strip() != END:
                j += 1
            if j == len(lines):
                sys.exit(f"{readme.name} line {i + 1}: `{lines[i].strip()}` has no `{END}`")
            out.extend(select(m.group(1), m.group(2), m.group(3)).split("\n"))
            out.append(END)
            i = j
        i += 1
    readme.write_text("\n".join(out))


def main():
    for page in pages():
        sync(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
