"""Batch work: sweep specifications, sweeps on local cores or Dask, result
tables and reports.
"""
