"""A robustness for every verdict (verdicts.py, docs/testing.md#robustness): its sign is the
verdict on every expectation of the bundled release suite run against a good and a
miscalibrated controller; in closed form it is the limit less the worst value; an STL formula
and the bench's own always give the same margin; it reaches junit.xml by each expectation's
name, the API's table and the pytest item; a malformed formula in a suite is exit 2 naming its
position."""
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import pgbox_sim as pg

RELEASE = "config/tests/zf_8hp70_car.yaml"
CASES = ["launch_50_pct", "part_load_upshifts", "kick_down_from_6", "garage_N_to_D"]


@pytest.fixture(scope="module")
def tables():
    """The release suite's verdicts on three cases, against the example set and against its
    miscalibrated variant (which fails some)."""
    good = pg.run_suite(RELEASE, offline=True, cases=CASES).to_pandas()
    bad = pg.run_suite(RELEASE, offline=True, cases=CASES,
                       controller={"example": "zf_8hp70_car_miscalibrated"}).to_pandas()
    return good, bad


def test_the_sign_of_the_robustness_is_the_verdict(tables):
    both = [t for t in tables]
    rows = sum(len(t) for t in both)
    assert rows > 2 * len(CASES) and not any(t["robustness"].isna().any() for t in both)
    failed = 0
    for table in both:
        for _, row in table.iterrows():
            if row["passed"]:
                assert row["robustness"] >= 0.0, row.to_dict()
            else:
                failed += 1
                assert row["robustness"] <= 0.0, row.to_dict()
    assert failed >= 1   # the miscalibrated set fails something: both signs were judged


def test_in_closed_form_the_margin_is_the_limit_less_the_worst_value(tables):
    """always with a max: max - the window's greatest value; a gear reached: half a gear;
    a shift metric with a max: its limit less the worst shift's; the built-in refusal check
    with nothing refused: +inf; each expectation labelled by its place."""
    good, _ = tables
    for _, row in good.iterrows():
        text = row["expectation"]
        if text.startswith("{always:") and "max:" in text and "min:" not in text:
            limit = float(text.split("max:")[1].split(",")[0].rstrip("}"))
            assert row["robustness"] == limit - row["worst"], row.to_dict()
        elif text.startswith("{within:") and "gear:" in text:
            assert row["robustness"] == 0.5
        elif text == "{never: command_rejected}":
            assert row["robustness"] == math.inf and row["label"] == "built_in"
    assert set(good["label"]) >= {"expect[0]", "built_in"}


def test_an_stl_formula_and_always_give_the_same_margin(tmp_path):
    """G[0,6](engine_speed < 680) is always engine_speed max 680 over the same window; its
    junit property is named by the expectation's name; an implication's failure is placed at
    its consequent's worst state."""
    suite = tmp_path / "stl.yaml"
    suite.write_text(textwrap.dedent("""\
        name: stl_suite
        plant: zf_8hp70_car
        controller: {example: zf_8hp70_car}
        offline: true
        cases:
          - name: launch
            initial: {gear: 1, engine_speed: 78.5, brake: 1.0}
            duration: 6.0
            steps:
              - {brake: 0.0, wait: 0.5}
              - {pedal: 0.4}
            expect:
              - {always: engine_speed, max: 680.0, to: 6.0}
              - {stl: "G[0,6](engine_speed < 680)", name: REV}
              - {stl: "G[0,6](engine_speed < 680) implies G[0,4](vehicle_speed < 5)", name: SLOW}
        """))
    run = pg.run_suite(suite, out=tmp_path / "out")
    table = run.to_pandas().set_index("label")
    assert table.loc["REV", "robustness"] == table.loc["expect[0]", "robustness"] > 0.0
    slow = table.loc["SLOW"]
    assert not slow["passed"] and slow["robustness"] < 0.0
    assert slow["time"] == pytest.approx(4.0)   # the consequent's worst: the speed at 4 s
    props = _properties(tmp_path / "out" / "junit.xml")
    assert props["robustness.REV"] == table.loc["REV", "robustness"]
    assert props["robustness.SLOW"] == slow["robustness"]
    assert props["robustness.built_in"] == math.inf
    report = (tmp_path / "out" / "report.md").read_text()
    assert f"(robustness {slow['robustness']:+.6g})" in report
    # the pytest item carries them too
    xml = tmp_path / "pytest.xml"
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", str(suite),
                           f"--junitxml={xml}", "-p", "no:cacheprovider"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 1 and "robustness -" in done.stdout, done.stdout
    assert set(_properties(xml)) >= {"robustness.REV", "robustness.SLOW"}


def _properties(path):
    """The properties of the one testcase of a JUnit file, read by the standard library's
    parser (junitparser's TestCase gives no properties)."""
    import xml.etree.ElementTree as ET
    cases = list(ET.parse(path).getroot().iter("testcase"))
    assert len(cases) == 1
    return {p.get("name"): float(p.get("value")) if p.get("name").startswith("robustness.")
            else p.get("value") for p in cases[0].iter("property")}


@pytest.mark.parametrize("formula, words", [
    ("G[0,20](vehicle_sped < 53.6)", "position 8: 'vehicle_sped' is not a state field "
                                     "(nearest: vehicle_speed"),
    ("G[0,20](vehicle_speed <)", "position 23: expected a number"),
])
def test_a_malformed_formula_in_a_suite_is_exit_2_naming_the_position(tmp_path, formula, words):
    suite = tmp_path / "bad.yaml"
    suite.write_text(textwrap.dedent(f"""\
        name: bad
        plant: zf_8hp70_car
        controller: {{example: zf_8hp70_car}}
        cases:
          - name: c
            duration: 1.0
            expect:
              - {{stl: "{formula}", name: AT1}}
        """))
    done = subprocess.run([sys.executable, "-m", "pgbox_sim.cli.main", "test", str(suite),
                           "--out", str(tmp_path / "o"), "--offline"],
                          capture_output=True, text=True)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "cases[0].expect[0].stl:" in lines[0] and words in lines[0], lines
