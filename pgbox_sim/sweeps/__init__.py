"""Sweeps, for whoever maps a calibration: sweep files, their cases run on Dask, the Parquet table and its report."""
