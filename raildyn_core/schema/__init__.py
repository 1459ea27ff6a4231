"""The request and result models (pydantic) that the library, the command line and the service share:
the scenario, the base of every request, and the blocks of a run's result."""
