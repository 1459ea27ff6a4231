"""The ``raildyn`` command line."""
