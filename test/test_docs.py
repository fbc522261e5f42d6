"""The documentation stands alone: every relative link in the README and docs/ resolves inside
the repository (files and #anchors), and no document points outside it."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
             *sorted((ROOT / "test").rglob("*.md"))]
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")
CODE_BLOCK = re.compile(r"```.*?```", re.S)


def _links(path):
    return LINK.findall(CODE_BLOCK.sub("", path.read_text()))


def _anchor(heading):
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path):
    text = CODE_BLOCK.sub("", path.read_text())
    return {_anchor(h) for h in re.findall(r"(?m)^#{1,6} (.+)$", text)}


def test_the_documents_are_there():
    names = {p.name for p in DOCUMENTS}
    assert {"README.md", "model.md", "node.md", "controller.md", "messages.md", "metrics.md",
            "recording.md", "colcon.md", "measured.md", "offline.md", "transmissions.md"} <= names


@pytest.mark.parametrize("doc", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves_inside_the_repository(doc):
    for target in _links(doc):
        if re.match(r"[a-z]+:", target):   # http:, https:, mailto: - not relative
            continue
        file_part, _, anchor = target.partition("#")
        dest = (doc.parent / file_part).resolve() if file_part else doc
        assert dest.is_relative_to(ROOT), f"{doc.name}: {target} points outside the repository"
        assert dest.exists(), f"{doc.name}: {target} does not exist"
        if anchor:
            assert dest.suffix == ".md", f"{doc.name}: {target}: anchor into a non-Markdown file"
            assert anchor in _anchors(dest), f"{doc.name}: {target}: no heading #{anchor}"


@pytest.mark.parametrize("doc", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_document_points_outside_the_repository(doc):
    text = doc.read_text()
    assert "../shared" not in text and "MODEL.md" not in text, doc.name


def test_the_link_check_is_not_vacuous(tmp_path):
    """A broken link and a link out of the tree are both caught by the rules above."""
    bad = tmp_path / "bad.md"
    bad.write_text("[a](missing.md) [b](../../outside.md) [c](#nowhere)\n# Here\n")
    targets = _links(bad)
    assert targets == ["missing.md", "../../outside.md", "#nowhere"]
    assert not (tmp_path / "missing.md").exists()
    assert "nowhere" not in _anchors(bad) and "here" in _anchors(bad)
