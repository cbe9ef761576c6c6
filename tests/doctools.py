"""Reading the command examples out of the documents (README.md, docs/*.md), for the tests that
run them (tests/e2e/test_readme.py, tests/e2e/test_plugin.py)."""

from __future__ import annotations

import re


def doc_commands(text: str) -> list[tuple[int, str]]:
    """(line number, command) of every `sonify ...` line in the text's command blocks: lines indented
    four spaces (a trailing backslash continues one), and lines of fenced blocks (a `# comment` after
    the command dropped). Inline `sonify ...` in running text is not a command block."""
    out, current, start, fenced = [], "", 0, False
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        text_ = line.strip()
        if current:
            current += " " + text_.rstrip("\\").strip()
            if not text_.endswith("\\"):
                out.append((start, current))
                current = ""
            continue
        if fenced and line.startswith("sonify "):
            out.append((n, re.sub(r"\s+#.*$", "", text_)))
        elif not fenced and line.startswith("    sonify "):
            if text_.endswith("\\"):
                current, start = text_.rstrip("\\").strip(), n
            else:
                out.append((n, text_))
    return out
