"""Log lines as JSON objects, one a line (``RAILDYN_LOG_FORMAT=json``), for the API and the workers.

A line has ``ts`` (UTC, ISO 8601), ``level``, ``logger``, ``msg``, ``pid`` and whatever the call put in
``extra``: the job events (``job_event`` below) carry ``event`` (job_started, job_finished, job_failed,
job_retry), ``kind``, ``task_id``, ``job_id`` and, at the end, ``duration_s``. A log shipper keys on
those fields instead of parsing the text. The standard library's ``json`` does the encoding: this
module only chooses the fields.
"""

from __future__ import annotations

import json
import logging
import sys
from datetime import UTC, datetime
from typing import Any

#: Attributes every LogRecord has: anything else on a record came from ``extra``.
_STANDARD = set(vars(logging.makeLogRecord({}))) | {"message", "asctime", "taskName"}

#: Loggers whose handlers uvicorn sets up before the app is built.
_UVICORN = ("uvicorn", "uvicorn.error", "uvicorn.access")


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out = {"ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
               "level": record.levelname, "logger": record.name, "msg": record.getMessage(), "pid": record.process}
        out.update((k, v) for k, v in vars(record).items() if k not in _STANDARD and k not in out)
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def configure_logging(fmt: str, level: int | str = logging.INFO) -> None:
    """With ``fmt == "json"``: every handler of the root and uvicorn loggers formats JSON (the root gets a
    stderr handler at ``level`` if it has none). ``"text"`` leaves logging as the process set it up."""
    if fmt != "json":
        return
    root = logging.getLogger()
    if not root.handlers:
        root.addHandler(logging.StreamHandler(sys.stderr))
        root.setLevel(level)
    formatter = JsonFormatter()
    for name in ("", *_UVICORN):
        for handler in logging.getLogger(name).handlers:
            handler.setFormatter(formatter)


def job_event(log: logging.Logger, event: str, kind: str, task_id: str, job_id: str, level: int = logging.INFO,
              msg: str = "", **fields: Any) -> None:
    """Log one job event with its ids (and ``fields``, such as ``duration_s`` or ``reason``)."""
    text = msg or f"{kind} {task_id}: {event.removeprefix('job_')} (job {job_id})"
    log.log(level, text, extra={"event": event, "kind": kind, "task_id": task_id, "job_id": job_id, **fields})
