"""raildyn service: the HTTP API (FastAPI) in front of RQ workers that run ``raildyn_core``.

``app.main`` assembles the ASGI app; ``app.tasks`` admits and enqueues tasks and reconciles them with their
jobs. What the API shares with ``worker/`` (settings, storage, queues, metrics' counters) is ``service/``.
Importing this package does not import FastAPI.
"""
