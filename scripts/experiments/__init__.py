"""Many runs: sweeps, margins, families, the engine that places them (local pool or Dask),
their statistics, run comparison."""
