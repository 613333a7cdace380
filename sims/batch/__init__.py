"""Many runs: Table III (:mod:`.reproduce`) and sweeps (:mod:`.sweep`), resumable, locally or on Dask."""
