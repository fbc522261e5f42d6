"""The benchmarks of pgbox_sim, outside the package they measure: run from the repository's root as
``python -m benchmarks.<area>.<bench>`` (``make bench`` runs them), by what they measure: the model
core (``model/``), the gearbox_sim node (``node/``), the test bench (``testbench/``), sweeps
(``sweeps/``) and bags (``bags/``). Each prints its figures beside a baseline measured in the same
run."""
