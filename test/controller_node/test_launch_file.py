"""The launch file for full Jazzy installs (launch is not installable here, so it is checked
statically): it names executables that setup.py installs, parameter files that exist, and
parameters that the nodes declare."""
import ast
import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch" / "gearbox_loop.launch.py"


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def _kw(call, key):
    return next(k.value for k in call.keywords if k.arg == key)


def test_launch_file_names_what_the_package_installs():
    tree = ast.parse(LAUNCH.read_text())
    scripts = set(re.findall(r'"(\w+) = pgbox_sim\.', (ROOT / "setup.py").read_text()))
    assert 'glob("launch/*.launch.py")' in (ROOT / "setup.py").read_text()
    nodes = _calls(tree, "Node")
    names = {ast.literal_eval(_kw(n, "executable")) for n in nodes}
    assert names == {"gearbox_sim", "shift_controller"} and names <= scripts
    for node in nodes:
        exe = ast.literal_eval(_kw(node, "executable"))
        params_file = ROOT / "config" / "params" / f"{exe}.yaml"
        assert f"'{exe}.yaml'" in ast.unparse(_kw(node, "parameters"))
        declared = yaml.safe_load(params_file.read_text())[f"/**/{exe}"]["ros__parameters"]
        overrides = [d for d in ast.walk(_kw(node, "parameters")) if isinstance(d, ast.Dict)]
        for d in overrides:
            for key in d.keys:
                assert ast.literal_eval(key) in declared, (exe, ast.literal_eval(key))
