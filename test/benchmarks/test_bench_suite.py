"""The offline bench's benchmark (benchmarks/testbench/bench_suite.py): the cases named, the least of the
repeats, bad arguments."""
from benchmarks.testbench import bench_suite


def test_a_case_repeated_counts_its_least_cpu_time(capsys):
    assert bench_suite.main(["--case", "garage_N_to_D", "--repeat", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("zf_8hp70_car_release: 1 cases, 2.5 s simulated in ")
    assert "(the least of 2 runs each)" in out and "goal 25x" in out


def test_bad_arguments_exit_2_naming_them(capsys):
    assert bench_suite.main(["--case", "no_such_case"]) == 2
    assert "--case no_such_case: no such case" in capsys.readouterr().err
    assert bench_suite.main(["--repeat", "0"]) == 2
    assert "--repeat 0: must be >= 1" in capsys.readouterr().err
