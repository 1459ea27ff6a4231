"""The ``raildyn`` command: the core in-process, no server needed.

Exit codes: 0 success, 2 invalid input (message on stderr), 3 numerical failure of a run.

Commands from other packages join through the entry-point group ``raildyn.commands`` (see
``extra_commands``), so the core names none of them: the service's ``submit`` is declared in
pyproject.toml, not here.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

from pydantic import ValidationError

from raildyn_core.cli.inputs import geometry_file as _geometry
from raildyn_core.cli.inputs import read_json as _read_json
from raildyn_core.cli.inputs import vehicle_file as _vehicle
from raildyn_core.errors import SimulationError


def _finite(doc: object) -> object:
    """The document with every NaN or infinity as None: JSON has no NaN (``json.dump`` would write an
    invalid ``NaN``), and null is what the service answers for the same values."""
    if isinstance(doc, float):
        return doc if math.isfinite(doc) else None
    if isinstance(doc, dict):
        return {k: _finite(v) for k, v in doc.items()}
    if isinstance(doc, list | tuple):
        return [_finite(v) for v in doc]
    return doc


def _print(doc: object) -> None:
    json.dump(_finite(doc), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def plain(text: str) -> str:
    """Help text without the reStructuredText literals of the docstrings (``raildyn`` -> raildyn)."""
    return re.sub(r"``(.+?)``", r"\1", text)


def _format_validation(err: ValidationError) -> str:
    parts = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "scenario"
        # a message that names its own field (track.type ...) needs no prefix
        parts.append(e["msg"] if e["msg"].startswith(loc + ".") else f"{loc}: {e['msg']}")
    return "invalid scenario: " + "; ".join(parts)


def cmd_run(args) -> int:
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    scenario = Scenario.model_validate(_read_json(args.file))
    sim = simulate(scenario)
    doc = _finite(sim.result.model_dump(mode="json"))
    if args.save:
        from raildyn_core.report.export import write_outputs

        paths = write_outputs(Path(args.save), scenario, sim, doc, args.figure_format)
        print(f"wrote {len(paths)} files to {args.save}: {', '.join(p.name for p in paths)}", file=sys.stderr)
    _print(doc)
    return 0


def cmd_reproduce(args) -> int:
    from raildyn_core.report.reproduce import format_table, reproduce

    sims: dict = {}
    rep = reproduce(keep=sims if args.report else None)
    if args.json:
        _print(rep)
    else:
        print(format_table(rep))
    if args.report:
        from raildyn_core.report.paper import write_paper_report

        path = write_paper_report(Path(args.report), rep, sims)
        print(f"report written to {path}", file=sys.stderr)
    return 0


def cmd_modes(args) -> int:
    from raildyn_core.analysis import modes

    doc = modes(args.speed_kmh, _vehicle(args.vehicle), contact_geometry=_geometry(args.contact_geometry))
    # oscillatory modes first, by frequency: they are the ones a reader looks for (0.46 / 0.78 / 1.21 Hz);
    # the real (overdamped, frequency 0) ones follow, by their decay rate
    doc["modes"] = sorted(doc["modes"], key=lambda m: (m["frequency_hz"] == 0, m["frequency_hz"] or
                                                        m["natural_frequency_hz"]))
    if args.format == "table":
        print(modes_table(doc))
    else:
        _print(doc)
    return 0


def _num(x: object, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def modes_table(doc: dict) -> str:
    """``raildyn modes --format table``: one line per mode, as ``cmd_modes`` orders them (oscillatory
    by frequency, then the overdamped ones), with the body that moves most in it."""
    head = f"{'#':>3}  {'frequency Hz':>12}  {'natural Hz':>10}  {'damping':>8}  {'Re(s) 1/s':>10}  " \
           f"{'dominant motion':<22}  {'front':>5}  label"
    lines = [f"linear model at {doc['speed_kmh']:g} km/h: {'stable' if doc.get('stable') else 'UNSTABLE'}, "
             f"{len(doc['modes'])} modes", head, "-" * len(head)]
    for k, m in enumerate(doc["modes"], 1):
        part = m.get("participation") or {}
        dom = max(part, key=lambda key: part[key]) if part else ""
        share = f"{dom} {part[dom]:.0%}" if dom else "-"
        front = m.get("front_share")  # share of the motion in the front bogie's bodies
        lines.append(f"{k:>3}  {_num(m.get('frequency_hz'), '12.4f')}  {_num(m.get('natural_frequency_hz'), '10.4f')}"
                     f"  {_num(m.get('damping_ratio'), '8.4f')}  {_num(m.get('eigenvalue_re'), '10.3f')}  "
                     f"{share:<22}  {_num(front, '5.0%')}  {m.get('label', '')}")
    return "\n".join(lines)


def cmd_critical_speed(args) -> int:
    from raildyn_core.analysis import critical_speed

    if args.file is not None:
        from raildyn_core.analysis.critical_speed import CriticalSpeedRequest

        if args.vehicle is not None:
            raise ValueError("--vehicle: give the vehicle inside the request file, not both")
        req = CriticalSpeedRequest.model_validate(_read_json(args.file))
        _print((req.model_copy(update={"nonlinear": True}) if args.nonlinear else req).run())
        return 0
    _print(critical_speed(_vehicle(args.vehicle), include_nonlinear=args.nonlinear))
    return 0


def cmd_domain(args) -> int:
    from raildyn_core.analysis import domain

    if args.figure:
        _figure_format(args.figure)  # refuse a bad name before minutes of runs
    doc = domain(_read_json(args.file))
    if args.figure:
        from raildyn_core.report.figures_analysis import render_domain_map

        Path(args.figure).write_bytes(render_domain_map(doc, _figure_format(args.figure)))
    _print(doc)
    return 0


def _figure_format(path: str) -> str:
    fmt = Path(path).suffix.lstrip(".").lower()
    if fmt not in ("png", "svg"):
        raise ValueError(f"--figure {path}: the file name must end in .png or .svg")
    return fmt


def cmd_sensitivity(args) -> int:
    from raildyn_core.analysis.sensitivity import sensitivity

    if args.figure:
        _figure_format(args.figure)  # refuse a bad name before the few seconds of work
    doc = sensitivity(_vehicle(args.vehicle), args.speed_kmh, contact_geometry=_geometry(args.contact_geometry))
    if args.figure:
        from raildyn_core.report.figures_analysis import render_tornado

        Path(args.figure).write_bytes(render_tornado(doc, _figure_format(args.figure),
                                                     title=args.vehicle or "paper vehicle"))
    _print(doc)
    return 0


def cmd_stochastic(args) -> int:
    from raildyn_core.analysis.stochastic import StochasticRequest, stochastic

    data = _read_json(args.file)
    if args.confidence is not None and isinstance(data, dict):
        data = {**data, "confidence": args.confidence}  # validated with the file's fields: 0 < c < 1
    _print(stochastic(StochasticRequest.model_validate(data)))
    return 0


def cmd_conicity(args) -> int:
    from raildyn_core.analysis.conicity import ConicityRequest, conicity

    if args.figure:
        _figure_format(args.figure)  # refuse a bad name before the work
    req = ConicityRequest.model_validate(_read_json(args.file))
    doc = conicity(req)
    if args.figure:
        from raildyn_core.report.figures_conicity import render_conicity

        wheel, rail = req.profiles()[:2]
        title = f"{req.wheel_profile if isinstance(req.wheel_profile, str) else 'wheel'} / " \
                f"{req.rail_profile if isinstance(req.rail_profile, str) else 'rail'}"
        Path(args.figure).write_bytes(render_conicity(doc, (wheel.y, wheel.z), (rail.y, rail.z),
                                                      _figure_format(args.figure), title=title))
    _print(doc)
    return 0


def cmd_report(args) -> int:
    from raildyn_core.report.paper import write_scenarios_report

    data = _read_json(args.file)
    if isinstance(data, dict) and "ensemble" in data:  # N seeds of one random-track scenario
        from raildyn_core.analysis.ensemble import EnsembleSpec

        data = [s.model_dump(mode="json") for s in EnsembleSpec.model_validate(data["ensemble"]).scenarios()]
    scenarios = data["scenarios"] if isinstance(data, dict) and "scenarios" in data else data
    if isinstance(scenarios, dict):
        scenarios = [scenarios]
    path = write_scenarios_report(Path(args.out), scenarios, title=args.title)
    print(f"report written to {path}", file=sys.stderr)
    return 0


def cmd_track_import(args) -> int:
    """Read a recording CSV with its mapping, write the measured track JSON, print what was done."""
    from raildyn_core.track.recording import RecordingMapping, check_size, import_recording

    path = Path(args.file)
    check_size(path.stat().st_size)  # before reading a file beyond the limit
    mapping = RecordingMapping(
        name=args.name or path.stem, csv=path.read_text(), delimiter=args.delimiter,
        chainage_column=args.chainage_column, chainage_unit=args.chainage_unit,
        alignment_columns=args.alignment_columns, alignment_column=args.alignment_column,
        alignment_unit=args.alignment_unit, sign=args.sign, gauge_column=args.gauge_column,
        step_m=args.step_m, max_gap_m=args.max_gap_m, band=args.band)
    doc = import_recording(mapping)
    Path(args.out).write_text(json.dumps(doc["track"]))
    _print({k: v for k, v in doc.items() if k != "track"} | {"track_file": args.out})
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The parser of the core's own commands (``main`` adds the names of the extra ones)."""
    p = argparse.ArgumentParser(prog="raildyn", description=plain(__doc__),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("run", help="run a scenario (JSON file or - for stdin), print the result document")
    s.add_argument("file")
    s.add_argument("--save", metavar="DIR", help="also write result.json, timeseries.csv, timeseries.mat and "
                   "the figures (acceleration, creepage, track, psd, forces, compare) into DIR")
    s.add_argument("--figure-format", choices=("png", "svg"), default="png", help="format of the --save figures")
    s.set_defaults(func=cmd_run)
    s = sub.add_parser("reproduce", help="run the paper's Tables 3 and 4, print ours beside the paper's")
    s.add_argument("--json", action="store_true", help="print the comparison as JSON")
    s.add_argument("--report", metavar="DIR", help="also write an HTML report with figures to DIR")
    s.set_defaults(func=cmd_reproduce)
    s = sub.add_parser("modes", help="eigenvalues and labelled modes of the linear model at a speed")
    s.add_argument("--speed-kmh", type=float, required=True)
    s.add_argument("--vehicle", help="JSON file of vehicle parameter overrides")
    s.add_argument("--format", choices=("json", "table"), default="json",
                   help="json (default: the whole document) or table (one line per mode)")
    s.add_argument("--contact-geometry", help='JSON file of the contact geometry (docs/contact-geometry.md) '
                   'or "paper"; the linear model then runs on its table')
    s.set_defaults(func=cmd_modes)
    s = sub.add_parser("critical-speed", help="linear critical speed (least damping crosses zero)")
    s.add_argument("file", nargs="?", help='request file (or -): {"vehicle": {...}, "contact_geometry": ..., '
                   '"nonlinear": false}')
    s.add_argument("--vehicle", help="JSON file of vehicle parameter overrides")
    s.add_argument("--nonlinear", action="store_true", help="also the non-linear model's hunting (a minute or "
                   "more): the speed where it stops on a ramp down, where a small disturbance starts it")
    s.set_defaults(func=cmd_critical_speed)
    s = sub.add_parser("domain", help="applicability domain of the linear model (JSON request file)")
    s.add_argument("file")
    s.add_argument("--figure", metavar="PATH", help="also write the speed-by-amplitude map (.png or .svg)")
    s.set_defaults(func=cmd_domain)
    s = sub.add_parser("sensitivity", help="elasticities of the linear critical speed and of the QN1 ride "
                       "comfort to every vehicle parameter, ranked")
    s.add_argument("--vehicle", help="JSON file of vehicle parameter overrides")
    s.add_argument("--speed-kmh", type=float, default=200.0, help="speed of the comfort evaluation (default 200)")
    s.add_argument("--figure", metavar="PATH", help="also write the tornado chart (.png or .svg)")
    s.add_argument("--contact-geometry", help='JSON file of the contact geometry (docs/contact-geometry.md) or '
                   '"paper"; adds the elasticities to gauge, rail inclination, flange-back spacing and wheel diameter')
    s.set_defaults(func=cmd_sensitivity)
    s = sub.add_parser("stochastic", help="linear model's exact stationary response to a random-track scenario "
                       "(JSON file or -): expected RMS, PSDs, comfort, P(valid) and the verdict at a confidence")
    s.add_argument("file")
    s.add_argument("--confidence", type=float, default=None,
                   help="valid when P(no creepage exceedance and no flange contact) >= this (0 < c < 1; "
                        "default the file's confidence, else 0.95)")
    s.set_defaults(func=cmd_stochastic)
    s = sub.add_parser("conicity", help="EN 15302 equivalent conicity of a wheel/rail profile pair (JSON file or -: "
                       "the contact geometry and amplitudes_mm), with Delta r(y) and the contact points")
    s.add_argument("file")
    s.add_argument("--figure", metavar="PATH", help="also write Delta r, conicity and contact points (.png or .svg)")
    s.set_defaults(func=cmd_conicity)
    s = sub.add_parser("report", help="run scenarios from a JSON file (a scenario, a list, {\"scenarios\": [...]} "
                       "or {\"ensemble\": {...}}) and write an HTML report")
    s.add_argument("file")
    s.add_argument("--out", required=True, metavar="DIR")
    s.add_argument("--title", default="raildyn report")
    s.set_defaults(func=cmd_report)
    s = sub.add_parser("track", help="track recordings: 'track import FILE.csv ...' writes a measured track JSON")
    tsub = s.add_subparsers(dest="track_command", required=True)
    t = tsub.add_parser("import", help="read a recording CSV with its column mapping; write the track JSON "
                        "(the 'track' of a scenario) to --out and print length, step, cleaning and quality")
    t.add_argument("file")
    t.add_argument("--out", required=True, metavar="TRACK.json")
    t.add_argument("--name")
    t.add_argument("--delimiter", default=",")
    t.add_argument("--chainage-column", required=True)
    t.add_argument("--chainage-unit", default="m", help="m or km")
    g = t.add_mutually_exclusive_group(required=True)
    g.add_argument("--alignment-columns", nargs=2, metavar=("LEFT", "RIGHT"),
                   help="the two rails' columns: their mean is the centreline")
    g.add_argument("--alignment-column", help="a centreline column")
    t.add_argument("--alignment-unit", default="mm", help="mm or m")
    t.add_argument("--sign", default="right", help="right (default: positive toward the right rail) or left")
    t.add_argument("--gauge-column")
    t.add_argument("--step-m", type=float, help="uniform step to resample to (default: the median step)")
    t.add_argument("--max-gap-m", type=float, default=5.0, help="longest gap bridged (default 5 m)")
    t.add_argument("--band", help="D1 (3-25 m), D2 (25-70 m) or D3 (70-150 m) band-pass")
    t.set_defaults(func=cmd_track_import)
    return p


#: the entry-point group of commands from outside the core
COMMANDS_GROUP = "raildyn.commands"


def extra_commands(p: argparse.ArgumentParser, with_help: bool = False) -> dict[str, EntryPoint]:
    """The commands other installed packages add, named in ``p``'s help, by name, unloaded.

    Contract: an entry point ``NAME = "package.module:function"`` in the group ``raildyn.commands`` makes
    ``raildyn NAME ARGS...`` call ``function(ARGS)`` (the list of str after the name); it parses them itself,
    its ``--help`` included, and returns the exit code. A name the core has is left out (never shadowed).
    ``with_help`` imports each for its help line, its docstring's first line; else only its module is named.
    """
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    extra = {ep.name: ep for ep in sorted(entry_points(group=COMMANDS_GROUP), key=lambda e: e.name)
             if ep.name not in sub.choices}
    for name, ep in extra.items():
        doc = _first_line(ep) if with_help else f"see {name} --help"
        sub.add_parser(name, help=f"{plain(doc)} ({ep.module})")
    return extra


def _first_line(ep: EntryPoint) -> str:
    try:
        return (ep.load().__doc__ or ep.name).strip().splitlines()[0]
    except Exception as e:  # a broken extra command must not take the core's help with it
        return f"cannot be imported: {type(e).__name__}: {e}"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    # an extra command is imported for its help line only when the top-level help is printed
    extra = extra_commands(parser, with_help=not argv or argv[0] in ("-h", "--help"))
    if argv[:1] and argv[0] in extra:  # the command owns every argument after its name, --help included
        command: Callable[[list[str]], int | None] = extra[argv[0]].load()
        return int(command(argv[1:]) or 0)
    args = parser.parse_args(argv)
    from raildyn_core.simulation.memory import keep_freed_memory

    keep_freed_memory()  # a run's arrays reuse mapped pages instead of faulting in fresh ones
    try:
        return args.func(args)
    except ValidationError as e:
        print(_format_validation(e), file=sys.stderr)
        return 2
    except json.JSONDecodeError as e:
        print(f"invalid JSON: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"no such file: {e.filename}", file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"simulation failed: {e}", file=sys.stderr)
        return 3
    except ValueError as e:
        print(f"invalid input: {e}", file=sys.stderr)
        return 2
