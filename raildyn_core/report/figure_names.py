"""Names of a run's figures, apart from the modules that draw them: the service declares them in its
OpenAPI schema without importing matplotlib at start-up."""

#: The single-run figures of :func:`raildyn_core.report.figures.render`, in the order the docs list them.
FIGURE_NAMES = ("acceleration", "creepage", "track", "psd", "forces")
#: The two models on the same axes (:mod:`raildyn_core.report.figures_compare`): a figure of its own, served at
#: /scenarios/{id}/figures/compare.{png,svg} and written by ``raildyn run --save`` when both models ran.
COMPARE_FIGURE = "compare"

__all__ = ["COMPARE_FIGURE", "FIGURE_NAMES"]
