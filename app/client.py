"""``raildyn submit FILE.json --url URL [--wait] [--out results.csv|json]``: submit to a running service.

FILE (``-`` for standard input) holds one of:

- a scenario: ``{"speed_kmh": 200, "track": {...}}``;
- a batch: ``{"scenarios": [...], "title": ...}``, or a bare list of scenarios;
- a sweep: ``{"base": {...scenario...}, "speeds_kmh": [...], "amplitudes_mm": [...]}`` (or the same
  under ``"sweep"``), expanded by the service into the product of the lists;
- an ensemble: ``{"ensemble": {"scenario": {...random track...}, "n_seeds": 20}}`` (or ``"seeds": [...]``),
  or a random-track scenario with ``--seeds N``: N realisations as one batch. With ``--wait`` the
  ensemble statistics (mean, sd, 95 % interval of the mean and of the runs, both models and their
  difference, the exact spectral RMS beside them) are printed on standard error and, with
  ``--ensemble-out FILE``, written there as JSON.

Without ``--wait`` it prints the service's answer (ids). With ``--wait`` it names the batch (its id and
the URL of its HTML report) and shows a progress bar on standard error until every scenario has finished
or failed, then writes the results table, one row per scenario, to ``--out`` (CSV or JSON by the file's
extension) or as JSON to standard output.

Exit status: 0 all finished, 1 some failed, 2 request refused or file unreadable, 3 service unreachable
or the wait timed out.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Any, TextIO

import httpx

DEFAULT_URL = "http://localhost:8000"
BAR_WIDTH = 30


def load_request(text: str) -> tuple[str, dict[str, Any]]:
    """("scenario" | "batch", request body) from the file's JSON."""
    data = json.loads(text)
    if isinstance(data, list):
        return "batch", {"scenarios": data}
    if not isinstance(data, dict):
        raise ValueError("the file must hold a JSON object (scenario, batch or sweep) or a list of scenarios")
    if "scenarios" in data or "sweep" in data or "ensemble" in data:
        return "batch", data
    if "base" in data:
        sweep = dict(data)
        title = sweep.pop("title", "")
        return "batch", {"title": title, "sweep": sweep}
    return "scenario", data


def _problem_text(r: httpx.Response) -> str:
    try:
        p = r.json()
    except ValueError:
        return f"HTTP {r.status_code}: {r.text[:500]}"
    lines = [f"HTTP {r.status_code} {p.get('title', '')}: {p.get('detail', '')}"]
    lines += [f"  {e['field']}: {e['message']}" for e in p.get("errors", [])]
    return "\n".join(lines)


def _bar(done: int, total: int, failed: int, progress: float) -> str:
    filled = round(BAR_WIDTH * progress)
    return (f"\r[{'#' * filled}{'-' * (BAR_WIDTH - filled)}] {done}/{total} done"
            + (f", {failed} failed" if failed else "") + f" {progress:4.0%}")


def _wait(http: httpx.Client, path: str, poll_s: float, timeout_s: float | None, err: TextIO) -> dict:
    """Poll ``path`` until no scenario is queued or started; returns the last state."""
    t0 = time.monotonic()
    while True:
        r = http.get(path)
        r.raise_for_status()
        state = r.json()
        if "total" in state:  # a batch
            total, failed = state["total"], state["failed"]
            done = state["finished"] + failed + state["deleted"]
            finished = state["status"] == "finished"
        else:
            total, failed = 1, int(state["status"] == "failed")
            finished = state["status"] in ("finished", "failed")
            done = int(finished)
        err.write(_bar(done, total, failed, 1.0 if finished else state["progress"]))
        err.flush()
        if finished:
            err.write("\n")
            return state
        if timeout_s is not None and time.monotonic() - t0 > timeout_s:
            err.write("\n")
            raise TimeoutError(f"not finished after {timeout_s:g} s")
        time.sleep(poll_s)


def _rows(http: httpx.Client, kind: str, accepted: dict, state: dict) -> list[dict]:
    if kind == "batch":
        r = http.get(f"/batches/{accepted['id']}/results")
        r.raise_for_status()
        return r.json()
    from app import table  # the batch table brings the storage models: not at `raildyn --help`

    return [table.row(0, state["id"], state["status"], state["scenario"], state.get("result"), state.get("error"),
                      failure_kind=state.get("failure_kind"))]


def _write(rows: list[dict], out: str | None) -> None:
    if out is None:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif out.endswith(".csv"):
        from app import table

        Path(out).write_text(table.to_csv(rows))
    else:
        Path(out).write_text(json.dumps(rows, indent=2) + "\n")


def _announce(kind: str, accepted: dict, base_url: str, err: TextIO) -> None:
    """Name what was accepted (standard error), so the batch and its report can be found later."""
    if kind == "batch":
        err.write(f"batch {accepted['id']}: {accepted['total']} scenarios, {accepted['new']} new; "
                  f"report: {base_url}/batches/{accepted['id']}/report\n")
    else:
        dedup = " (already stored)" if accepted.get("deduplicated") else ""
        err.write(f"scenario {accepted['id']}{dedup}: {base_url}/scenarios/{accepted['id']}\n")
    err.flush()


def _print_ensembles(doc: dict, err: TextIO) -> None:
    """The ensemble statistics of a batch, a few lines per ensemble (RMS accelerations)."""
    for g in doc.get("ensembles", []):
        tr = g["scenario"].get("track", {})
        err.write(f"ensemble: {g['scenario'].get('speed_kmh')} km/h, {tr.get('quality')}, {g['n']} seeds, "
                  f"band {tr.get('wavelength_band_m')} m, scaling {tr.get('scaling')}\n")
        spectral = (g.get("spectral") or {}).get("acceleration_rms", {})
        for point in ("centre", "front", "rear"):
            key = f"acceleration_rms.{point}"
            cells = []
            for m, st in [*g["models"].items(), ("diff %", g["difference_pct"].get(key))]:
                st = st.get(key) if m != "diff %" else st
                if st and st.get("ci95_mean"):
                    cells.append(f"{m} {st['mean']:.4g} +- {st['sd']:.2g} (CI {st['ci95_mean'][0]:.4g}-"
                                 f"{st['ci95_mean'][1]:.4g}, runs {st['p2_5_p97_5'][0]:.4g}-{st['p2_5_p97_5'][1]:.4g})")
            exact = f"spectral {spectral[point]:.4g}; " if point in spectral else ""
            err.write(f"  RMS {point}: {exact}{'; '.join(cells)}\n")


def main(argv: list[str] | None = None) -> int:
    """post a scenario, batch or sweep to a raildyn server (see submit --help)

    ``raildyn submit``: the core's command line finds this function through the entry point ``submit``
    of the group ``raildyn.commands`` (pyproject.toml) and hands it every argument after ``submit``.
    """
    # the module docstring without its reStructuredText literals (``...``)
    p = argparse.ArgumentParser(prog="raildyn submit", description=re.sub(r"``(.+?)``", r"\1", __doc__),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="scenario, batch or sweep JSON file ('-' for standard input)")
    p.add_argument("--url", default=DEFAULT_URL, help=f"service base URL (default {DEFAULT_URL})")
    p.add_argument("--wait", action="store_true", help="show progress until done, then write the table")
    p.add_argument("--out", help="results table file: .csv or .json (default: JSON on standard output)")
    p.add_argument("--poll", type=float, default=1.0, help="seconds between status requests (default 1)")
    p.add_argument("--timeout", type=float, default=None, help="give up waiting after this many seconds")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="run a random-track scenario as an ensemble of N seeds (0..N-1)")
    p.add_argument("--ensemble-out", help="with --wait: write the ensemble statistics to this JSON file")
    args = p.parse_args(argv)

    try:
        text = sys.stdin.read() if args.file == "-" else Path(args.file).read_text()
        kind, body = load_request(text)
        if args.seeds is not None:
            if kind != "scenario":
                raise ValueError("--seeds takes one random-track scenario, not a batch")
            kind, body = "batch", {"ensemble": {"scenario": body, "n_seeds": args.seeds}}
    except (OSError, ValueError) as e:
        print(f"raildyn submit: cannot read {args.file}: {e}", file=sys.stderr)
        return 2
    try:
        with httpx.Client(base_url=args.url.rstrip("/"), timeout=120) as http:
            r = http.post("/batches" if kind == "batch" else "/scenarios", json=body)
            if r.status_code >= 400:
                print(f"raildyn submit: refused: {_problem_text(r)}", file=sys.stderr)
                return 2
            accepted = r.json()
            if not args.wait:
                json.dump(accepted, sys.stdout, indent=2)
                sys.stdout.write("\n")
                return 0
            _announce(kind, accepted, args.url.rstrip("/"), sys.stderr)
            path = (f"/batches/{accepted['id']}?include_results=false" if kind == "batch"
                    else f"/scenarios/{accepted['id']}")
            state = _wait(http, path, args.poll, args.timeout, sys.stderr)
            rows = _rows(http, kind, accepted, state)
            if kind == "batch" and "ensemble" in body:
                r = http.get(f"/batches/{accepted['id']}/ensemble")
                r.raise_for_status()
                _print_ensembles(r.json(), sys.stderr)
                if args.ensemble_out:
                    Path(args.ensemble_out).write_text(json.dumps(r.json(), indent=2) + "\n")
    except (httpx.HTTPError, TimeoutError) as e:
        print(f"raildyn submit: {args.url}: {e}", file=sys.stderr)
        return 3
    _write(rows, args.out)
    return 1 if any(r["status"] == "failed" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
