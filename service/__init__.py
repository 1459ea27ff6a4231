"""What the API (``app``) and the workers (``worker``) both use, none of it web code: the settings
(``config``), everything the service keeps (``storage``), the RQ queues (``queue``), deployments, the
job counters behind ``GET /metrics``, JSON logging, and the deferred analyses' job side. It imports
``raildyn_core`` and never ``app``, ``worker``, FastAPI or Starlette (tests/test_imports.py)."""
