"""The Python API, for an engineer in a notebook or a script: load a plant, simulate a drive against a controller, run a suite, and get tables back (import pgbox_sim as pg; docs/python.md)."""
