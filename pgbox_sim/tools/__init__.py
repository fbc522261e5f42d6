"""Tools around the model: the pgbox-sim CLI, benchmarks, the BDF comparison, plots and scoring against a reference."""
