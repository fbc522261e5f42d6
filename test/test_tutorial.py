"""docs/tutorial.md, run as it stands: each file block (```python title="my_tcu.py"```) is
written where the reader is, each bash block's commands run in order (``cd``, ``source
.venv/bin/activate`` and ``&&`` as a shell would take them), each with the exit status its
``# exit N`` comment gives (0 without one), and every line of the text block after a bash
block is in what that block printed. The reader's clone is this repository (a link to it), the
reader's home a folder of the test's own; the node of the tutorial runs in ROS, in lockstep."""
import os
import re
import shlex
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"
BLOCK = re.compile(r'```(\w+)(?: title="([^"]+)")?\n(.*?)```', re.S)


def _blocks():
    """``(language, title, text)`` of the tutorial's code blocks, in order."""
    return [m.groups() for m in BLOCK.finditer(TUTORIAL.read_text())]


class Reader:
    """The reader's shell: a working directory and an environment, commands run one by one."""

    def __init__(self, home):
        self.cwd, self.env = home, dict(os.environ, HOME=str(home))

    def run(self, line):
        """Run one line of a bash block; what it printed."""
        command, _, comment = line.partition("  #")
        status = re.search(r"exit (\d+)", comment)
        want = int(status.group(1)) if status else 0
        parts = command.split("&&")
        return "".join(self._one(part.strip(), want if k == len(parts) - 1 else 0)
                       for k, part in enumerate(parts))

    def _one(self, command, want):
        words = shlex.split(command)
        if words[0] == "cd":   # the logical path, as bash's cd takes it
            target = re.sub(r"^~", self.env["HOME"], words[1])
            self.cwd = Path(os.path.normpath(self.cwd / target))
            assert self.cwd.is_dir(), command
            return ""
        if words[0] == "source":   # a venv's activate: its bin first on PATH
            venv = (self.cwd / words[1]).resolve().parents[1]
            self.env.update(VIRTUAL_ENV=str(venv),
                            PATH=f"{venv / 'bin'}{os.pathsep}{self.env['PATH']}")
            return ""
        done = subprocess.run(["bash", "-c", command], cwd=self.cwd, env=self.env,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == want, \
            f"{command!r}: exit {done.returncode}, the tutorial says {want}\n" \
            f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        return done.stdout + done.stderr


def test_the_tutorial_runs_as_written(tmp_path):
    (tmp_path / "pgbox_sim").symlink_to(ROOT, target_is_directory=True)
    reader = Reader(tmp_path)
    blocks = _blocks()
    ran = {"bash": 0, "file": 0, "text": 0}
    printed = None
    for language, title, text in blocks:
        if title:   # a file of the reader's, written where the reader is
            assert reader.cwd == tmp_path / "my_tcu", f"{title}: written outside ~/my_tcu/"
            (reader.cwd / title).write_text(text)
            ran["file"] += 1
        elif language == "bash":
            printed = "".join(reader.run(line) for line in text.splitlines()
                              if line.strip() and not line.lstrip().startswith("#"))
            ran["bash"] += 1
        elif language == "text":
            assert printed is not None, "a text block before any command"
            for want in filter(str.strip, text.splitlines()):
                assert want.strip() in printed, f"{want.strip()!r} not printed:\n{printed}"
            ran["text"] += 1
            printed = None
    # what the tutorial promises was done, done
    assert ran == {"bash": 7, "file": 5, "text": 6}, ran
    home = tmp_path / "my_tcu"
    assert (home / "out" / "ros" / "bags" / "second_with_E_stuck_open").is_dir()
    assert (home / "out" / "offline" / "second_with_E_stuck_open.png").stat().st_size > 0
    report = (home / "out" / "pytest" / "my_tcu" / "report.md").read_text()
    assert "launch_and_second: passed" in report
    assert "controller `python: my_tcu:MyTcu`" in report   # --pgbox-controller's, offline
    assert 'tests="1"' in (home / "out" / "pytest" / "junit_pytest.xml").read_text()


def test_the_readme_points_to_the_tutorial_first():
    readme = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\((docs/[^)#]+)", readme)
    assert links and links[0] == "docs/tutorial.md", links[:3]
