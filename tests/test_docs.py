"""docs/architecture.md against the code it describes, parsed from the text: the encoders it lists
are the registry's built-ins (no more, no fewer), and its table of shipped presets names each
preset's encoder, front-end cell statistic and encoder statistic as the preset files resolve them.
(The dependency rule's lists are held to the import graph in tests/test_layout.py.) The README and
the docs point only at files that exist in the repository."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from sonify.encoders import registry
from sonify.params import build
from sonify.preset import load_preset
from sonify.presets import names as shipped_names
from sonify.stereo.frontend import FrontEndParams

ROOT = Path(__file__).resolve().parents[1]
ARCH = (ROOT / "docs" / "architecture.md").read_text()
NONE = "—"


def doc_encoders(text: str = ARCH) -> list[str]:
    """The encoder names in the packages table's ``sonify.encoders`` row: "the encoders (a, b, …)"."""
    row = next(line for line in text.splitlines() if line.startswith("| `sonify.encoders` |"))
    m = re.search(r"the encoders \(([^)]*)\)", row)
    assert m, f"no 'the encoders (...)' list in the sonify.encoders row: {row}"
    return [n.strip() for n in m.group(1).split(",")]


def doc_presets(text: str = ARCH) -> dict[str, tuple[str, str, str]]:
    """The shipped-presets table: preset -> (encoder, [frontend] statistic, [encoder] statistic)."""
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("| preset | encoder |"))
    out = {}
    for line in lines[head + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        assert len(cells) == 4, line
        out[cells[0]] = tuple(cells[1:])
    return out


def builtin_encoders() -> set[str]:
    """The names the registry resolves to sonify's own distribution (the built-ins)."""
    return {n for n in registry.available() if registry.origin(n).distribution == registry.BUILTIN_DIST}


def test_the_doc_lists_every_builtin_encoder_and_no_other():
    listed = doc_encoders()
    assert len(listed) == len(set(listed)), listed
    assert set(listed) == builtin_encoders()


def resolved(name: str) -> tuple[str, str, str]:
    """What a shipped preset selects: its encoder, the front end's statistic and (when the encoder
    has one) the encoder's own statistic, after the defaults fill what the file leaves out."""
    preset = load_preset(name)
    front = build(FrontEndParams, preset.section("frontend"), f"{name} [frontend]")
    params = build(registry.get(preset.encoder).Params, preset.section("encoder"), f"{name} [encoder]")
    return preset.encoder, front.statistic, getattr(params, "statistic", NONE)


def test_the_doc_table_of_presets_matches_the_preset_files():
    table = doc_presets()
    assert set(table) == set(shipped_names())
    for name, row in sorted(table.items()):
        assert row == resolved(name), f"docs/architecture.md says {name}: {row}; the preset file: {resolved(name)}"


def test_the_doc_parsers_see_a_wrong_doc():
    """The parsers read what the text says: an encoder dropped from the list, or a preset's
    statistic changed, is seen (so the two tests above can fail)."""
    fewer = ARCH.replace(", nearest)", ")", 1)
    assert "nearest" not in doc_encoders(fewer) and set(doc_encoders(fewer)) != builtin_encoders()
    wrong = ARCH.replace("| `varde-belt` | `varde-belt` | `nearest` | `nearest` |",
                         "| `varde-belt` | `varde-belt` | `nearest` | `mode` |", 1)
    assert doc_presets(wrong)["varde-belt"] != resolved("varde-belt")


_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
#: a path into the repository (a top-level folder, then a file) or an upper-case document (DESIGN.md)
_TOP = ("docs", "samples", "presets", "sonify", "stereo", "encoders", "tests")
_PATH = re.compile(r"(?<![\w./-])((?:%s)/[A-Za-z0-9_./*-]*[A-Za-z0-9_*]|[A-Z][A-Z0-9_]+\.md)\b" % "|".join(_TOP))


def missing_files(text: str, where: Path) -> list[str]:
    """Markdown link targets (relative to ``where``) and repository paths named in ``text`` that do
    not exist; a path may be a glob (samples/scenes/*.toml) or name a folder."""
    missing = []
    for target in _LINK.findall(text):
        if "://" not in target and not (where / target).exists():
            missing.append(target)
    for name in _PATH.findall(text):
        if not ((ROOT / name).exists() or (where / name).exists() or any(ROOT.glob(name))):
            missing.append(name)
    return sorted(set(missing))


@pytest.mark.parametrize("doc", ["README.md", "docs/architecture.md", "docs/encoders.md", "docs/reliability.md",
                                 "docs/api.md"])
def test_docs_point_only_at_files_in_the_repository(doc):
    """Markdown links resolve, and every file or folder of the repository a document names
    (samples/..., presets/..., DESIGN.md) exists."""
    path = ROOT / doc
    assert not (missing := missing_files(path.read_text(), path.parent)), \
        f"{doc} points at files not in the repository: {missing}"


def test_the_file_check_sees_a_missing_file():
    assert missing_files("the full form of DESIGN.md, samples/no-such.toml, [x](nowhere.md)", ROOT) == \
        ["DESIGN.md", "nowhere.md", "samples/no-such.toml"]
    assert missing_files("README.md, samples/scenes, presets/*.toml, [a](docs/encoders.md)", ROOT) == []
