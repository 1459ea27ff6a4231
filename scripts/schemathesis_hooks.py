"""Schemathesis hooks of ``scripts/schemathesis``: counts the schema-valid requests answered 422 or 413.

``schemathesis.toml`` lets positive-data acceptance take a 422 (and, on the operations that plan large work,
a 413) on the operations it names, for the rules JSON Schema cannot state (docs/service.md, "Schemathesis").
This check keeps that relaxation honest: it records every positive case of those operations and the ones
answered so (with the field and type of the first error), writes the counts to ``$RAILDYN_ST_COUNTS`` (JSON)
for the script's closing note, and fails the run when more than ``MAX_SHARE`` of them were refused:
schema-valid must mean "almost always run".
"""

from __future__ import annotations

import json
import os
from collections import Counter
from typing import Any

import schemathesis

#: largest share of the relaxed operations' positive cases that may get the relaxed 422 or 413
RELAXED = (413, 422)
MAX_SHARE = 0.25


def _relaxed_operations() -> set[str]:
    import tomllib
    from pathlib import Path

    doc = tomllib.loads((Path(__file__).resolve().parents[1] / "schemathesis.toml").read_text())
    return {name for op in doc.get("operations", []) for name in op.get("include-name", [])}


@schemathesis.check
class relaxed_422_count:  # noqa: N801 - the check's name as schemathesis reports it
    """Count (never fail per response) the positive cases of the relaxed operations answered 422 or 413."""

    def __init__(self) -> None:
        self.relaxed = _relaxed_operations()
        self.positive: dict[str, set[str]] = {}
        self.refused: dict[str, dict[str, str]] = {}

    def after_response(self, ctx: Any, response: Any, case: Any) -> None:
        label = case.operation.label
        meta = case.meta
        if label not in self.relaxed or meta is None or not meta.generation.mode.is_positive:
            return
        self.positive.setdefault(label, set()).add(case.id)  # sets: re-invoked on shrinking and replay
        if response.status_code in RELAXED:
            try:
                err = response.json()["errors"][0]
                why = f"{response.status_code} {err.get('field')}: {err.get('type') or err.get('message', '')[:60]}"
            except (ValueError, KeyError, IndexError, TypeError):
                why = "?"
            self.refused.setdefault(label, {})[case.id] = why

    def after_run(self, ctx: Any) -> None:
        n_pos = sum(len(s) for s in self.positive.values())
        n_422 = sum(len(s) for s in self.refused.values())
        counts = {
            "positive_cases": n_pos, "relaxed_422": n_422,
            "per_operation": {op: {"positive": len(self.positive[op]), "422": len(self.refused.get(op, {}))}
                              for op in sorted(self.positive)},
            "reasons": Counter(w for d in self.refused.values() for w in d.values()).most_common(),
        }
        out = os.environ.get("RAILDYN_ST_COUNTS")
        if out:
            with open(out, "w") as f:
                json.dump(counts, f, indent=1)
        if n_pos and n_422 > MAX_SHARE * n_pos:
            raise AssertionError(f"{n_422} of {n_pos} schema-valid cases of the relaxed operations were refused "
                                 f"with 422 or 413 (more than {MAX_SHARE:.0%}): the schema does not say what runs")
