"""Looking at runs, for whoever reads a result: plots, scoring against a reference, the BDF comparison, gearbox tables and the step benchmark behind pgbox-sim bench and info."""
