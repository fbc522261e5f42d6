"""benchmarks/model/bench_thermal.py runs and prints what docs/measured.md quotes (a ratio per round);
the car it builds without temperatures has none, the other has them."""
from benchmarks.model.bench_thermal import car, main


def test_the_bench_compares_the_car_with_and_without_temperatures(capsys):
    assert car(False).thermal is None and car(False).atf_sensor is None
    assert car(True).thermal is not None
    assert main(["--steps", "200", "--rounds", "2"]) == 0
    out = capsys.readouterr().out
    assert out.count("with temperatures") == 2 and "median ratio" in out
