"""Post-processing of a run's time series: statistics and verdicts, spectra, ride comfort (EN 12299,
Sperling), wheel-rail forces and running safety (EN 14363), and the compiled filters they use."""
