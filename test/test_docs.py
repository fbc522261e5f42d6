"""The documentation stands alone: every relative link in the README and docs/ resolves inside
the repository (files and #anchors), and no document points outside it."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")),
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


# -- every command the documents give still starts ------------------------------------------

#: Documents that name old commands on purpose: the table of what moved, the lab notebook.
RECORDS_OF_THE_PAST = {"moved.md"}
PYTHON_M = re.compile(r"python -m ((?:pgbox_sim|benchmarks)(?:\.\w+)+)")
SUBCOMMAND = re.compile(r"pgbox-sim ([a-z][a-z-]+)")
MAKE = re.compile(r"`make ([a-z][a-z-]+)")


def documented_commands():
    """({python -m module}, {pgbox-sim subcommand}, {make target}) named by the README and
    docs/ (not docs/history/ nor moved.md, which record the names of the past)."""
    modules, subcommands, targets = set(), set(), set()
    for doc in DOCUMENTS:
        if (doc.name in RECORDS_OF_THE_PAST or doc.parent.name == "history"
                or doc.is_relative_to(ROOT / "test")):
            continue
        text = doc.read_text()
        modules |= set(PYTHON_M.findall(text))
        subcommands |= set(SUBCOMMAND.findall(text))
        targets |= set(MAKE.findall(text))
    return modules, subcommands, targets


def test_every_documented_command_still_starts():
    """Each ``python -m MODULE`` of the docs (the benchmarks among them), each ``pgbox-sim
    SUBCOMMAND`` and each ``make TARGET`` starts: ``--help`` answers with exit 0 (``make -n``
    for a target), from the repository's root as the docs say to run them."""
    import subprocess
    import sys
    from concurrent.futures import ThreadPoolExecutor
    modules, subcommands, targets = documented_commands()
    assert {"benchmarks.node.bench_node", "benchmarks.testbench.bench_suite",
            "pgbox_sim.controller_node.lockstep_container"} <= modules
    assert {"test", "run", "sweep", "bench"} <= subcommands and {"demo", "test", "bench"} <= targets
    cli = [sys.executable, "-c", "import sys; from pgbox_sim.cli.main import main; "
                                 "sys.exit(main(sys.argv[1:]))"]
    calls = [[sys.executable, "-m", m, "--help"] for m in sorted(modules)]
    calls += [cli + [s, "--help"] for s in sorted(subcommands)]
    calls += [["make", "-n", t] for t in sorted(targets)]

    def run(cmd):
        return cmd, subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
    with ThreadPoolExecutor(4) as pool:
        for cmd, proc in pool.map(run, calls):
            assert proc.returncode == 0, f"{' '.join(cmd[1:])}: {proc.stderr[-1500:]}"
            assert "Traceback" not in proc.stderr, f"{' '.join(cmd[1:])}: {proc.stderr[-1500:]}"


def test_the_old_import_paths_give_the_modules_at_their_new_places():
    """For one release, pgbox_sim.tools.X and pgbox_sim.ros.X (docs/moved.md) are the modules
    at their new places, with a DeprecationWarning naming the place; a benchmark's old name
    says where it went; every row of the table names a module that exists."""
    import importlib
    import subprocess
    import sys
    import warnings
    from pgbox_sim import _moved
    for old, new in _moved.MOVED.items():
        assert importlib.util.find_spec("pgbox_sim." + new) is not None, new
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from pgbox_sim.tools import suite_run as old_run
        import pgbox_sim.ros.bag as old_bag
    from pgbox_sim.recording import bag
    from pgbox_sim.testbench import suite_run
    assert old_run is suite_run and old_bag is bag
    assert any("pgbox_sim.testbench.suite_run" in str(w.message) for w in caught)
    with pytest.raises(ImportError, match="benchmarks.node.bench_node"):
        importlib.import_module("pgbox_sim.tools.bench_node")
    for old in _moved.BENCHMARKS:
        assert importlib.util.find_spec(_moved.BENCHMARKS[old]) is not None, old
    proc = subprocess.run([sys.executable, "-m", "pgbox_sim.tools.cli", "info", "six_speed"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and "ratio" in proc.stdout.lower(), proc.stderr[-2000:]
    table = (ROOT / "docs" / "moved.md").read_text()
    assert all(f"`pgbox_sim.{old}`" in table for old in _moved.MOVED)
