"""Run a scenario: build the track and the vehicle, integrate each model, summarise.

A scenario flows scenario.py -> track/ -> models/ -> integrate.py -> results.py.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from raildyn_core import track as trackmod
from raildyn_core.errors import InputError, SimulationError, UnstableModelError
from raildyn_core.models import linear, phasor
from raildyn_core.models.geometries import geometry_for, geometry_of
from raildyn_core.models.params import (
    N_STATE,
    Params,
    pack,
)
from raildyn_core.post import safety
from raildyn_core.post.comfort import comfort, comfort_compare
from raildyn_core.post.spectra import psd
from raildyn_core.post.statistics import compare, model_summary, validity
from raildyn_core.post.timeseries import TimeSeries
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.schema.scenario import (
    ComfortDiff,
    HarmonicTrack,
    MeasuredTrack,
    ModelResult,
    PointComfort,
    Psd,
    Result,
    Scenario,
    TrackQuality,
)
from raildyn_core.simulation import linear_response
from raildyn_core.simulation.fidelity import simulate_auto
from raildyn_core.simulation.integrate import choose_step
from raildyn_core.simulation.rk4_driver import checked_chunks
from raildyn_core.vehicle import DEFAULT_VEHICLE, Vehicle, derived_dict

#: Integration steps per second a worker sustains at least (a loaded core): the wall-time estimate's
#: rates, measured about 100k (RK4) and 650k (exact step) per s on one core of the development machine.
RK4_STEPS_PER_S = 40_000.0
LINEAR_STEPS_PER_S = 200_000.0
POST_S_PER_SAMPLE = 2.0e-5  # summaries, comfort filters and PSD per output sample and model, s

Progress = Callable[[float], None]


@dataclass
class Simulation:
    result: Result
    timeseries: dict[str, TimeSeries]


@dataclass
class Setup:
    """Everything both models need, built once per scenario."""

    scenario: Scenario
    P: Params
    A: np.ndarray
    B: np.ndarray
    irregularity: trackmod.Irregularity
    s0: float
    n_out: int
    dt_out: float
    derived: dict
    vehicle: Vehicle | None = None  # on its contact geometry (geometries.Geometry.linear)
    _T: np.ndarray | None = None

    @property
    def T(self) -> np.ndarray:
        """The non-linear model's kernel table (``geometries.Geometry.nonlinear``; empty on the paper's
        cone), built when first asked for: a linear run on profiles does not need it."""
        if self._T is None:
            v = self.vehicle if self.vehicle is not None else DEFAULT_VEHICLE
            self._T = geometry_of(v).nonlinear(v, self.P)[1]
        return self._T


def prepare(scenario: Scenario) -> Setup:
    geometry = geometry_for(scenario.contact_geometry)
    v, c = geometry.linear(DEFAULT_VEHICLE.with_overrides(scenario.vehicle), scenario.contact_geometry)
    V = scenario.speed_ms
    P = pack(v, V, c)
    duration = scenario.resolved_duration_s()
    dt_out = 1.0 / scenario.sample_rate_hz
    lin = linear_response.linear_system(P, dt_out)  # cached: a sweep at one vehicle and speed builds it once
    A, B = lin.A, lin.B
    n_out = int(math.floor(duration / dt_out + 1e-9)) + 1
    irr = trackmod.build_irregularity(scenario.track, V, duration)
    s0 = trackmod.front_wheelset_start(scenario.track, v.a_c, v.a_b)
    derived = {**derived_dict(v, c), **geometry.derived(v)}  # on a table: where it was linearised
    return Setup(scenario, P, A, B, irr, s0, n_out, dt_out, derived, v)


def flange_angle_deg(T: np.ndarray | None) -> float | None:
    """The profiles' flange contact angle for Nadal's limit, the flatter flange's (the lower limit); None on
    the paper's cone and on profiles without a flange."""
    if T is None or T.shape[1] == 0:
        return None
    from raildyn_core.contact.table_load import H_HERTZ_1, H_SIN_1, HEAD

    s = [T[HEAD, H_SIN_1 + k] for k in (0, 1) if T[HEAD, H_HERTZ_1 + k] > 0]  # sides with a flange
    return math.degrees(math.asin(min(s))) if s else None


def excitation(setup: Setup, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return trackmod.wheelset_excitation(setup.irregularity, t, setup.scenario.speed_ms,
                                        setup.P.a_c, setup.P.a_b, setup.s0)


def linear_inputs(setup: Setup) -> linear_response.Inputs:
    """The excitation as the linear march's input rows (linear_response.march's ``inputs``)."""
    V = setup.scenario.speed_ms
    offsets = trackmod.wheelset_offsets(setup.P.a_c, setup.P.a_b)
    irr, s0 = setup.irregularity, setup.s0

    def fill(t: np.ndarray, U: np.ndarray) -> None:
        irr.inputs_into(s0 + V * t, offsets, V, U)
    return fill


def initial_state(setup: Setup) -> np.ndarray:
    """At rest, except for harmonic tracks: the linear model's steady state at t = 0.

    Starting at rest on an already displaced harmonic track is an artefact
    (docs/readings.md#simulation-choices); the exact periodic solution of the linear model removes
    the start-up transient of the linear run entirely and leaves the non-linear run a small one,
    decayed before the evaluation window.
    """
    phasor = harmonic_steady_state(setup)
    return np.zeros(N_STATE) if phasor is None else phasor[1].real.copy()


def harmonic_steady_state(setup: Setup) -> tuple[float, np.ndarray] | None:
    """(omega, x_hat) with x(t) = Re(x_hat e^(i omega t)) the linear model's periodic solution on a
    harmonic track, (i omega I - A) x_hat = B u_hat; None for other tracks and zero amplitude."""
    tr = setup.scenario.track
    if not isinstance(tr, HarmonicTrack) or tr.amplitude_mm == 0:
        return None
    V = setup.scenario.speed_ms
    omega = 2 * np.pi * V / tr.wavelength_at(V)
    z, zd, _ = excitation(setup, np.array([0.0, 0.5 * np.pi / omega]))
    u_hat = np.concatenate([z[:, 0] - 1j * z[:, 1], zd[:, 0] - 1j * zd[:, 1]])
    return omega, phasor.solve(setup.A, setup.B @ u_hat, omega)


def check_linear_stability(A: np.ndarray, P: Params | None = None) -> None:
    """A linear run above the critical speed only grows without bound: refuse it, naming the mode
    (its label from ``models.modal`` when the parameters ``P`` are given)."""
    ev, vec = np.linalg.eig(A)
    k = int(np.argmax(ev.real))
    worst = ev[k]
    if worst.real > 0:
        name = "a mode"
        if P is not None:
            from raildyn_core.models.modal import describe

            name = f"the {describe(P, worst, vec[:, k])['label']} mode"
        raise UnstableModelError(
            f"the linear model is unstable at this speed (above the critical speed): {name} at "
            f"{abs(worst.imag) / (2 * np.pi):.2f} Hz grows without bound (eigenvalue "
            f"{worst.real:.3g} {worst.imag:+.3g}j 1/s)")


def run_linear(setup: Setup, progress: Progress | None = None) -> tuple[TimeSeries, float]:
    """The linear run by linear_response: closed form on a harmonic track, modal march of the exact
    discretisation otherwise; every output row of one linear map of state and input."""
    lin = linear_response.linear_system(setup.P, setup.dt_out)
    if lin.eigenvalues.real.max() > 0:
        check_linear_stability(setup.A, setup.P)  # raises, naming the mode
    n, dt = setup.n_out, setup.dt_out

    def exc(t):
        return excitation(setup, t)

    phasor = harmonic_steady_state(setup)
    if phasor is not None:  # from the steady state the run is the steady state: no stepping needed
        Y, U = linear_response.harmonic(lin, exc, phasor[0], phasor[1], n, dt, progress)
    else:
        Y, U = linear_response.march(lin, exc, initial_state(setup), n, dt, progress, linear_inputs(setup))
    out = linear_response.split(lin, Y)
    creepage = np.empty((8, n))  # creepage (55) per contact from nu_x1, nu_x2, nu_y per wheelset
    # creepages are small: sqrt(x^2 + y^2) needs none of hypot's overflow guard
    linear_response.contact_creepages_into(out["creepage"], creepage)
    forces = out["wheel_force"]  # wheel forces Y, Q as output rows, like acc
    ts = TimeSeries(t_s=np.arange(n) * dt, acc=out["acc"], creepage=creepage, zeta_mm=U[:4] * 1e3,
                    y_rel_mm=out["y_rel"] * 1e3, flange_force_n=np.zeros((4, n)), wheel_y_n=forces[:8],
                    wheel_q_n=forces[8:], creepage_components=out["creepage"])  # a view: no copy
    return ts, lin.h


def run_nonlinear(setup: Setup, progress: Progress | None = None) -> tuple[TimeSeries, float]:
    lin = linear_response.linear_system(setup.P, setup.dt_out)  # cached: built by prepare
    h, n_sub = choose_step(setup.A, setup.P, setup.dt_out, setup.scenario.step_s, lin.eigenvalues, setup.T)
    n = setup.n_out
    acc, creep = np.empty((3, n)), np.empty((8, n))
    yrel, yfl = np.empty((4, n)), np.empty((4, n))
    zeta = np.empty((4, n))
    wy, wq = np.empty((8, n)), np.empty((8, n))
    # the automatic step's checks (a failure tried again at smaller steps; on a table the step within
    # SAFETY of the limit along the run) may run it again: a chunk overwrites its samples (rk4_driver)
    for c in checked_chunks(initial_state(setup), h, n_sub, n, setup.dt_out, setup.P,
                            lambda t: excitation(setup, t), setup.T, setup.scenario.step_s is None):
        c.raise_on_failure(setup.dt_out)
        h = setup.dt_out / c.n_sub
        sl = c.samples
        acc[:, sl], creep[:, sl], yrel[:, sl], yfl[:, sl] = c.acc, c.creep, c.yrel, c.yflange
        zeta[:, sl] = c.at_samples(c.Z)
        wy[:, sl], wq[:, sl] = c.wheel_y, c.wheel_q  # from the load iteration itself (normal_load.AUX_Y_1)
        if progress:
            progress((c.start + c.m) / n)
    ts = TimeSeries(t_s=np.arange(n) * setup.dt_out, acc=linear.reference_points(setup.P) @ acc, creepage=creep,
                    zeta_mm=zeta * 1e3, y_rel_mm=yrel * 1e3, flange_force_n=yfl, wheel_y_n=wy, wheel_q_n=wq)
    return ts, h


RUNNERS = {"linear": run_linear, "nonlinear": run_nonlinear}


def evaluation_start(scenario: Scenario) -> float:
    if scenario.evaluation_start_s is not None:
        return scenario.evaluation_start_s
    return scenario.track.default_evaluation_start_s(scenario.resolved_duration_s())


def simulate(scenario: Scenario, progress: Progress | None = None) -> Simulation:
    """Run every model of the scenario; raise SimulationError on a numerical failure."""
    if scenario.models == ["auto"]:
        return simulate_auto(scenario, simulate, progress)
    setup = prepare(scenario)
    start = evaluation_start(scenario)
    series: dict[str, TimeSeries] = {}
    summaries: dict[str, ModelResult] = {}
    comforts: dict[str, dict] = {}  # the plain comfort dicts, for comfort_compare
    models = list(scenario.models)
    # one BLAS thread for the whole run: its products are small, and a worker host runs a job per core
    with linear_response.few_blas_threads():
        for i, name in enumerate(models):
            def sub(frac, i=i):
                if progress:
                    progress((i + frac) / len(models))
            t0 = time.perf_counter()
            ts, h = RUNNERS[name](setup, sub)
            wall = time.perf_counter() - t0
            series[name] = ts
            summary = model_summary(ts, start, setup.P.sigma, h, wall)
            comforts[name] = comfort(ts, start_s=start)
            summary.comfort = {p: PointComfort.model_validate(c) for p, c in comforts[name].items()}
            summary.psd = Psd.model_validate(psd(ts, start_s=start))
            # Nadal at the profiles' flange angle once the non-linear model has the table (else 70 deg)
            summary.safety = safety.safety_of(ts, start, setup.P, flange_angle_deg(setup._T))
            summaries[name] = summary
    cmp = compare(summaries)
    if cmp is not None:
        diff = comfort_compare(comforts)
        cmp.comfort_diff_pct = ComfortDiff.model_validate(diff) if diff is not None else None
    result = Result(speed_kmh=scenario.speed_kmh, track=scenario.track,  # echoed: a result says what it is
                    models=summaries, validity=validity(summaries, scenario.creepage_limit),
                    compare=cmp, evaluation_window_s=[start, float(series[models[0]].t_s[-1])],
                    duration_s=float(series[models[0]].t_s[-1]), derived=setup.derived)
    if isinstance(scenario.track, MeasuredTrack) and scenario.track.x_m:
        from raildyn_core.track.recording import verdict_of_track  # scipy.signal: only a measured track's runs

        tq = verdict_of_track(scenario.track.x_m, scenario.track.zeta_mm, scenario.speed_kmh)
        result.track_quality = TrackQuality.model_validate(tq) if tq is not None else None
    return Simulation(result=result, timeseries=series)


@dataclass(frozen=True)
class WorkEstimate:
    """What a scenario costs before it runs: output samples and integration steps per model."""

    samples: int
    steps: dict[str, int]

    @property
    def total_steps(self) -> int:
        return sum(self.steps.values())

    def wall_time_s(self) -> float:
        """A generous wall-time estimate on one loaded core, s (job time-outs)."""
        rate = {"linear": LINEAR_STEPS_PER_S, "nonlinear": RK4_STEPS_PER_S}
        return 5.0 + sum(n / rate[m] + POST_S_PER_SAMPLE * self.samples for m, n in self.steps.items())


def estimate_work(scenario: Scenario) -> WorkEstimate:
    """Samples and integration steps of each model of ``scenario``, from the steps ``simulate`` will choose.

    Raises SimulationError for a ``step_s`` the non-linear run would refuse. Costs one eigenvalue problem
    of the linear model (milliseconds); builds no track.
    """
    dt_out = 1.0 / scenario.sample_rate_hz
    n_out = int(math.floor(scenario.resolved_duration_s() / dt_out + 1e-9)) + 1
    steps = {}
    for name in ("linear", "nonlinear") if scenario.models == ["auto"] else scenario.models:  # auto: at most both
        if name == "nonlinear":
            vehicle, geometry = tuple(sorted(scenario.vehicle.items())), _geometry_key(scenario)
            A, P = _linear_system(scenario.speed_kmh, vehicle, geometry)
            n_sub = choose_step(A, P, dt_out, scenario.step_s, T=nonlinear_table(vehicle, geometry))[1]
        else:
            n_sub = linear_response.linear_step(dt_out)[1]
        steps[name] = n_out * n_sub
    return WorkEstimate(samples=n_out, steps=steps)


def _geometry_key(scenario: Scenario) -> str:
    g = scenario.contact_geometry
    return g if isinstance(g, str) else g.model_dump_json()


@lru_cache(maxsize=64)
def _vehicle_on_geometry(vehicle: tuple[tuple[str, float], ...], geometry: str) -> tuple:
    """The vehicle and its contact constants, the same at every speed (half of a linear set-up's cost)."""
    geom = geometry if geometry == "paper" else ContactGeometry.model_validate_json(geometry)
    return geometry_for(geom).linear(DEFAULT_VEHICLE.with_overrides(dict(vehicle)), geom)


@lru_cache(maxsize=64)
def nonlinear_table(vehicle: tuple[tuple[str, float], ...], geometry: str) -> np.ndarray | None:
    """The non-linear model's kernel table on a geometry (read only by its callers); None on the cone.
    Cached: every admission estimate on the geometry asks for it (0.6 ms to rebuild)."""
    if geometry == "paper":
        return None
    v, _ = _vehicle_on_geometry(vehicle, geometry)
    return geometry_of(v).nonlinear(v, None)[1]


@lru_cache(maxsize=1024)
def _linear_system(speed_kmh: float, vehicle: tuple[tuple[str, float], ...],
                   geometry: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """(A, P) of the linear model at a speed (cached: a batch sweep repeats a few speeds many times);
    geometry: "paper" or the contact geometry's JSON."""
    v, c = _vehicle_on_geometry(vehicle, geometry)
    P = pack(v, speed_kmh / 3.6, c)
    with np.errstate(over="ignore", invalid="ignore"):  # judged below, in words
        A = linear.state_space(P)[0]
    if not np.all(np.isfinite(A)):
        raise InputError("vehicle: these parameters give the linear model non-finite coefficients (each value "
                         "may be in range, the vehicle as a whole is not): check the vehicle's parameters")
    A.setflags(write=False)
    return A, P


def linear_unstable(scenario: Scenario) -> bool:
    """True when the linear model grows without bound at the scenario's speed (above the critical speed)."""
    A, _ = _linear_system(scenario.speed_kmh, tuple(sorted(scenario.vehicle.items())),
                                  _geometry_key(scenario))
    return bool(np.linalg.eigvals(A).real.max() > 0)


def estimate_wall_time_s(scenario: Scenario) -> float:
    """A generous estimate of a run's wall time (for job timeouts), s, from its integration steps."""
    try:
        return estimate_work(scenario).wall_time_s()
    except SimulationError:  # refused by the run itself within milliseconds
        return 5.0
