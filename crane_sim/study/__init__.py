"""Parameter studies: a study file, its combinations run on Dask, a table of the results."""
