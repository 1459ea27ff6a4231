"""Schemathesis hooks of ``scripts/schemathesis``: counts the schema-valid requests answered 422 or 413.

``schemathesis.toml`` lets positive-data acceptance take a 422 (and, on the operations that plan large work,
a 413) on the operations it names, for the rules JSON Schema cannot state (docs/service.md, "Schemathesis").
This check keeps that relaxation honest: it records every positive case of those operations and the ones
answered so (with the field and type of the first error), writes the counts to ``$RAILDYN_ST_COUNTS`` (JSON)
for the script's closing note, and fails the run when more than ``MAX_SHARE`` of them were refused:
schema-valid must mean "almost always run".

A generated string is never a CSV whose header holds the generated column names, so ``map_case`` replaces
the text of most positive cases of POST /tracks and POST /track-files with a recording built from the case's
own mapping (``recording_csv``): its delimiter, column names, units and step. The service's
parser, cleaning and quality then run on well-formed input; one case in ``GARBAGE_ONE_IN`` keeps the
generated text, so that the refusal path stays tested; those are counted apart and left out of the share.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import random
import re
import zlib
from collections import Counter
from typing import Any

import schemathesis
from schemathesis.transport.serialization import Binary  # a generated file's type (map_case keeps it)

#: largest share of the relaxed operations' positive cases that may get the relaxed 422 or 413
RELAXED = (413, 422)
MAX_SHARE = 0.25
#: the recording operations and the body field that holds the CSV text
RECORDING_FIELD = {"POST /tracks": "csv", "POST /track-files": "file"}
#: one positive case of those in this many keeps its generated (garbage) text
GARBAGE_ONE_IN = 8
#: ids of the positive recording cases sent with their generated text (map_case; read by the check)
GARBAGE: set[str] = set()
#: ids of positive-labelled forms against the schema's exactly-one rule (both alignment fields or neither; map_case)
MISLABELLED: set[str] = set()
#: ids of those whose alignment column had the chainage's name (renamed: distinct_columns)
RENAMED: set[str] = set()


def _relaxed_operations() -> set[str]:
    import tomllib
    from pathlib import Path

    doc = tomllib.loads((Path(__file__).resolve().parents[1] / "schemathesis.toml").read_text())
    return {name for op in doc.get("operations", []) for name in op.get("include-name", [])}


def recording_csv(mapping: dict[str, Any], rng: random.Random) -> str:
    """A plausible recording for ``mapping``: chainage at its step (jittered by +-10 %, below the 1.5 x step
    that is a gap), a D1-D2 alignment wave of a few mm with noise and at times a spike, each rail the
    centreline +- half a gauge of about 1435 mm, in the mapping's units and delimiter."""
    step = mapping.get("step_m") or rng.choice([0.1, 0.25, 0.5, 1.0])
    n = int(min(2000, max(8, round(rng.uniform(150.0, 450.0) / step))))
    x0 = rng.uniform(0.0, 50_000.0)
    x = [x0 + step * (i + rng.uniform(-0.1, 0.1)) for i in range(n)]
    amp, lam = rng.uniform(0.5, 8.0), rng.uniform(5.0, 60.0)
    z = [amp * math.sin(2 * math.pi * xi / lam) + rng.gauss(0.0, 0.2) for xi in x]
    if rng.random() < 0.3:
        z[rng.randrange(n)] += rng.choice([-1, 1]) * 15.0  # a spike for the cleaning to replace
    gauge = [1435.0 + rng.gauss(0.0, 1.5) for _ in x]
    # every mapped column by its name as the header is read (stripped); the first role of a shared name wins
    columns: dict[str, list[float]] = {}
    columns.setdefault(mapping["chainage_column"].strip(), [xi / 1000.0 if mapping.get("chainage_unit") == "km"
                                                            else xi for xi in x])
    to_unit = 1e-3 if mapping.get("alignment_unit") == "m" else 1.0
    rails = mapping.get("alignment_columns")
    if rails and rails[0].strip() != rails[1].strip():
        columns.setdefault(rails[0].strip(), [(zi + g / 2) * to_unit for zi, g in zip(z, gauge, strict=True)])
        columns.setdefault(rails[1].strip(), [(zi - g / 2) * to_unit for zi, g in zip(z, gauge, strict=True)])
    else:
        columns.setdefault((rails[0] if rails else mapping.get("alignment_column") or "").strip(),
                           [zi * to_unit for zi in z])
    if mapping.get("gauge_column"):
        columns.setdefault(mapping["gauge_column"].strip(), gauge)
    buf = io.StringIO()
    w = csv.writer(buf, delimiter=mapping.get("delimiter") or ",", lineterminator=rng.choice(["\n", "\r\n"]))
    w.writerow(list(columns))
    w.writerows(zip(*(map(repr, v) for v in columns.values()), strict=True))
    return buf.getvalue()


@schemathesis.hook
def map_case(ctx: Any, case: Any) -> Any:
    """Most positive cases of the recording operations carry a recording built from their own mapping."""
    field = RECORDING_FIELD.get(case.operation.label)
    meta = case.meta
    if field is None or meta is None or not meta.generation.mode.is_positive or not isinstance(case.body, dict):
        return case
    seed = zlib.crc32(json.dumps(case.body, sort_keys=True, default=repr).encode())
    if seed % GARBAGE_ONE_IN == 0:
        GARBAGE.add(case.id)
        return case
    if field == "file" and ("alignment_columns" in case.body) == ("alignment_column" in case.body):
        # schemathesis' coverage phase labels positive a form that breaks its exactly-one rule (both alignment fields,
        # or neither): not schema-valid, refused by design like the garbage text
        MISLABELLED.add(case.id)
    rng = random.Random(seed)
    body = distinct_columns(case.body)
    if body != case.body:
        RENAMED.add(case.id)
    text = recording_csv(body, rng)
    if field == "file":  # at times with a spreadsheet's byte-order mark, which the route drops
        case.body = body | {"file": Binary((("\ufeff" if rng.random() < 0.2 else "") + text).encode())}
        # schemathesis re-judges an edited body against the schema, and a body holding a file is never valid
        # to it (Case._validate_component): the edit is taken as the case's start, its positive mode stands
        case._record_starting_state()
    else:
        case.body = body | {"csv": text}
    return case


def distinct_columns(mapping: dict[str, Any]) -> dict[str, Any]:
    """``mapping`` with an alignment column that has the chainage's name renamed (a "'" appended): the
    generator draws "0" for most names, and one column cannot be both (a rule JSON Schema cannot state,
    refused 422 by ``RecordingColumns``; tests/service/test_tracks_upload.py)."""
    chainage = mapping["chainage_column"].strip()

    def renamed(name: str) -> str:
        s = name.strip()
        return s[:199] + ("~" if s.endswith("'") else "'") if s == chainage else name

    out = dict(mapping)
    if mapping.get("alignment_columns"):
        out["alignment_columns"] = [renamed(c) for c in mapping["alignment_columns"]]
    elif mapping.get("alignment_column"):
        out["alignment_column"] = renamed(mapping["alignment_column"])
    return out


@schemathesis.check
class relaxed_422_count:  # noqa: N801 - the check's name as schemathesis reports it
    """Count (never fail per response) the positive cases of the relaxed operations answered 422 or 413."""

    def __init__(self) -> None:
        self.relaxed = _relaxed_operations()
        self.positive: dict[str, set[str]] = {}
        self.refused: dict[str, dict[str, str]] = {}
        self.apart: dict[tuple[str, str], set[str]] = {}
        self.apart_refused: dict[tuple[str, str], set[str]] = {}
        self.renamed: dict[str, set[str]] = {}

    def after_response(self, ctx: Any, response: Any, case: Any) -> None:
        label = case.operation.label
        meta = case.meta
        if label not in self.relaxed or meta is None or not meta.generation.mode.is_positive:
            return
        if case.id in GARBAGE or case.id in MISLABELLED:  # refused by design, counted apart
            kind = "garbage" if case.id in GARBAGE else "mislabelled"
            self.apart.setdefault((label, kind), set()).add(case.id)
            if response.status_code in RELAXED:
                self.apart_refused.setdefault((label, kind), set()).add(case.id)
            return
        self.positive.setdefault(label, set()).add(case.id)  # sets: re-invoked on shrinking and replay
        if case.id in RENAMED:
            self.renamed.setdefault(label, set()).add(case.id)
        if response.status_code in RELAXED:
            try:
                err = response.json()["errors"][0]
                # numbers blanked, so that one rule is one reason whatever the generated values
                msg = re.sub(r"\d[\d.e+-]*", "#", err.get("message", ""))[:60]
                field = re.sub(r"[.]\d+(?=[.]|$)", ".#", str(err.get("field")))
                why = f"{response.status_code} {field}: {err.get('type')} {msg!r}"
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
            "apart": [{"operation": op, "kind": kind, "cases": len(ids),
                       "refused": len(self.apart_refused.get((op, kind), set()))}
                      for (op, kind), ids in sorted(self.apart.items())],
            "renamed": {op: len(ids) for op, ids in sorted(self.renamed.items())},
        }
        out = os.environ.get("RAILDYN_ST_COUNTS")
        if out:
            with open(out, "w") as f:
                json.dump(counts, f, indent=1)
        if n_pos and n_422 > MAX_SHARE * n_pos:
            raise AssertionError(f"{n_422} of {n_pos} schema-valid cases of the relaxed operations were refused "
                                 f"with 422 or 413 (more than {MAX_SHARE:.0%}): the schema does not say what runs")
