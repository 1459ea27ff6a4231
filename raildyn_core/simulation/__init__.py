"""Running a scenario: the integrators (RK4 for the non-linear model, the first-order-hold march and the
phasor paths of the linear one), the auto-fidelity predictor, seeded ensembles and the malloc settings of
the processes that run them. See docs/architecture.md."""
