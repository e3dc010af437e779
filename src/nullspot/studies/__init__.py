"""Studies built on the solver's observables: sweeps, maps, model benchmark, design, DC ramp,
cone calibration and sensitivities. Each returns an ``xarray.Dataset`` with named dims and units."""
