"""Core benchmark: every figure of issue 12 in one run.

- Whole runs as ``raildyn run`` does them (validate the scenario, simulate, summaries, comfort, PSD,
  safety, the JSON document) on a random QN1 track at 160 km/h: the real-time factor of 300 s marginal
  over 30 s (so start-up and fixed costs drop out), for each model; and of the model alone.
- The same models through scipy's solve_ivp (RK45, plain NumPy right-hand sides) and our ratio to it.
- An estimate of the limit: non-linear, the cost of one right-hand-side evaluation times the 4 per RK4
  step the run needs; linear, the modal recursion plus one product of the output map over all samples.
- A sweep of 100 scenarios sharing vehicle and speed (random-track seeds), in one process (set-up
  reused), beside the same 100 with the set-up caches cleared before each, and beside separate
  ``raildyn run`` processes (a few timed, scaled to 100).
- Start-up of a fresh process (import, load the compiled kernels, a tiny run).

Run: ``.venv/bin/python bench/bench_core.py`` (about two minutes; ``--default-malloc`` to measure the
in-process runs without the malloc settings that ``raildyn`` and the workers apply, raildyn_core/simulation/memory.py).
The machine's load average is printed at the start and the end: on a shared machine compare the ratios of
one run, not figures across runs.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

DURATION_S = 300.0
SHORT_S = 30.0
SPEED_KMH = 160.0
SCIPY_SPAN_S = {"linear": 10.0, "nonlinear": 2.0}  # solve_ivp with a Python right-hand side is slow
SWEEP_N = 100
SWEEP_DURATION_S = 10.0
SEPARATE_RUNS = 4  # separate processes timed; scaled to SWEEP_N
REPEAT = 3  # best of, for the in-process timings


def scenario_doc(models, duration=DURATION_S, seed=1) -> dict:
    return {"speed_kmh": SPEED_KMH, "track": {"type": "random", "quality": "QN1", "seed": seed},
            "models": models, "duration_s": duration}


def raildyn_run(doc: dict) -> str:
    """What ``raildyn run`` does after reading the file: validate, simulate, serialise."""
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    return json.dumps(simulate(Scenario.model_validate(doc)).result.model_dump(mode="json"))


def best_of(f, n=REPEAT) -> float:
    """Least wall time of n calls, s."""
    return timed(f, n)[0]


def timed(f, n=REPEAT) -> tuple[float, float]:
    """(least wall time, least CPU time of this process) of n calls, s. On a loaded machine the CPU time
    is what the run costs; the wall time adds the waiting for a core."""
    wall = cpu = float("inf")
    for _ in range(n):
        t0, c0 = time.perf_counter(), time.process_time()
        f()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def whole_run_rtf(model: str) -> dict:
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.linear_response import few_blas_threads
    from raildyn_core.simulation.simulate import RUNNERS, prepare

    raildyn_run(scenario_doc([model], 1.0))  # warm-up: kernels loaded
    (t_long, c_long) = timed(lambda: raildyn_run(scenario_doc([model])))
    (t_short, c_short) = timed(lambda: raildyn_run(scenario_doc([model], SHORT_S)))
    sc_long, sc_short = (Scenario.model_validate(scenario_doc([model], d)) for d in (DURATION_S, SHORT_S))
    with few_blas_threads():  # as simulate runs them
        (m_long, mc_long) = timed(lambda: RUNNERS[model](prepare(sc_long)))
        (m_short, mc_short) = timed(lambda: RUNNERS[model](prepare(sc_short)))
    span = DURATION_S - SHORT_S
    return {"whole_s": t_long, "whole_rtf": span / (t_long - t_short), "whole_rtf_plain": DURATION_S / t_long,
            "whole_rtf_cpu": span / (c_long - c_short), "model_s": m_long, "model_rtf": span / (m_long - m_short),
            "model_rtf_cpu": span / (mc_long - mc_short)}


def scipy_rtf(model: str) -> float:
    """The same model through solve_ivp (RK45); the non-linear right-hand side runs as plain Python/NumPy
    (numba disabled in this subprocess), the linear one as A @ x + B @ u."""
    span = SCIPY_SPAN_S[model]
    code = f"""
import time, numpy as np
from scipy.integrate import solve_ivp
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import prepare, excitation
from raildyn_core.models.nonlinear import rhs_numpy
from raildyn_core.models.params import mass_diagonal
s = prepare(Scenario.model_validate({scenario_doc([model], span)!r}))
minv = 1.0 / mass_diagonal(s.P)
def f_lin(t, x):
    z, zd, _ = excitation(s, np.array([t]))
    return s.A @ x + s.B @ np.concatenate([z[:, 0], zd[:, 0]])
def f_non(t, x):
    z, zd, zdd = excitation(s, np.array([t]))
    return rhs_numpy(x, z[:, 0], zd[:, 0], zdd[:, 0], s.P, minv)[0]
f = f_lin if "{model}" == "linear" else f_non
t0 = time.perf_counter()
sol = solve_ivp(f, (0, {span}), np.zeros(38), method="RK45", rtol=1e-6, atol=1e-9,
                t_eval=np.arange(0, {span}, 0.005))
print({span} / (time.perf_counter() - t0), sol.status)
"""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if model == "nonlinear" else "0"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.split()[0])


def nonlinear_limit_rtf() -> tuple[float, float]:
    """(real-time factor if the run cost only its right-hand sides, microseconds per evaluation): one
    compiled evaluation timed along the states of a real run, each evaluated a second time so that the
    normal-load iteration starts from its own converged loads (the fewest creep-force evaluations an
    evaluation can need), times 4 per RK4 step."""
    from numba import njit

    from raildyn_core.models.nonlinear import N_AUX, rhs
    from raildyn_core.models.params import N_STATE, mass_diagonal
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.integrate import choose_step, rk4_run
    from raildyn_core.simulation.simulate import excitation, prepare

    @njit
    def evaluate_along(X, Z, Zd, Zdd, P, minv, stride, reps):
        xdot = np.empty(X.shape[0])
        aux = np.zeros((4, N_AUX))
        acc = 0.0
        for s in range(X.shape[1]):
            for _ in range(reps):
                rhs(X[:, s], Z[:, stride * s], Zd[:, stride * s], Zdd[:, stride * s], P, minv, xdot, aux)
                acc += xdot[0]
        return acc

    s = prepare(Scenario.model_validate(scenario_doc(["nonlinear"], SHORT_S)))
    h, n_sub = choose_step(s.A, s.P, s.dt_out, None)
    minv = 1.0 / mass_diagonal(s.P)
    n = s.n_out
    t = np.arange(2 * n * n_sub + 1) / (2 * n_sub) * s.dt_out
    Z, Zd, Zdd = (np.ascontiguousarray(a) for a in excitation(s, t))
    outs = [np.empty((k, n)) for k in (3, 8, 4, 4, N_STATE, 8, 8, 8)]  # rk4_run's outputs, in order
    rk4_run(np.zeros(N_STATE), h, n_sub, n, Z, Zd, Zdd, s.P, minv, *outs)
    X = np.ascontiguousarray(outs[4])
    evaluate_along(X[:, :4], Z, Zd, Zdd, s.P, minv, 2 * n_sub, 1)
    once = timed(lambda: evaluate_along(X, Z, Zd, Zdd, s.P, minv, 2 * n_sub, 1))[1]  # CPU time
    twice = timed(lambda: evaluate_along(X, Z, Zd, Zdd, s.P, minv, 2 * n_sub, 2))[1]
    per_eval = (twice - once) / n
    return 1.0 / (4 * n_sub * s.scenario.sample_rate_hz * per_eval), per_eval * 1e6


def linear_limit_rtf() -> float:
    """Real-time factor if a linear run cost only the modal recursion and one product of the output map
    over all samples of the 300 s run (the march's own two products and kernel, no track, no
    post-processing)."""
    from raildyn_core.models.params import N_STATE
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation import linear_response as lr
    from raildyn_core.simulation.simulate import prepare

    s = prepare(Scenario.model_validate(scenario_doc(["linear"], 1.0)))
    lin = lr.linear_system(s.P, s.dt_out)
    n = int(DURATION_S * s.scenario.sample_rate_hz) + 1
    W = np.random.default_rng(0).normal(size=(n * lin.n_sub, N_STATE)) * 1e-9
    Xa = np.ones((n, lin.Ca.shape[1]))
    Y = np.empty((lin.Ca.shape[0], n))

    def core():
        lr.modal_run(np.zeros(N_STATE), lin.n_pairs, lin.diag, lin.off, W, lin.n_sub, n, Xa)
        with lr.few_blas_threads():
            np.matmul(lin.Ca, Xa.T, out=Y)
    core()
    return DURATION_S / timed(core)[1]  # CPU time


def sweep() -> dict:
    """Throughput of SWEEP_N scenarios sharing vehicle and speed (random-track seeds, both models)."""
    from raildyn_core.simulation import linear_response as lr
    from raildyn_core.simulation.integrate import _step_limit

    docs = [scenario_doc(["linear", "nonlinear"], SWEEP_DURATION_S, seed=k) for k in range(1, SWEEP_N + 1)]
    raildyn_run(docs[0])
    t0 = time.perf_counter()
    for d in docs:
        raildyn_run(d)
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    for d in docs:
        lr._system.cache_clear()
        _step_limit.cache_clear()
        raildyn_run(d)
    cold = time.perf_counter() - t0
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for d in docs[:SEPARATE_RUNS]:
            path = os.path.join(tmp, "s.json")
            with open(path, "w") as fh:
                json.dump(d, fh)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "raildyn_core", "run", path], check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
    separate = float(np.mean(walls)) * SWEEP_N
    return {"warm_s": warm, "cold_s": cold, "separate_s": separate}


def startup_s() -> tuple[float, float]:
    """(wall, CPU) seconds of a fresh process that imports the core, loads the compiled kernels and makes
    a tiny run; medians of 3."""
    code = "import raildyn_core; raildyn_core.warmup()"
    walls, cpus = [], []
    for _ in range(3):
        r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        walls.append(time.perf_counter() - t0)
        cpus.append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
    return float(np.median(walls)), float(np.median(cpus))


def main() -> None:
    import argparse

    from raildyn_core.simulation.memory import keep_freed_memory

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--default-malloc", action="store_true",
                   help="leave glibc's malloc as it is, instead of the settings `raildyn` and the workers apply")
    args = p.parse_args()
    # the in-process runs stand for `raildyn run`, which keeps freed memory (raildyn_core/simulation/memory.py)
    malloc = "glibc defaults" if args.default_malloc else (
        "raildyn's (keep_freed_memory)" if keep_freed_memory() else "glibc defaults (mallopt unavailable)")
    load0 = os.getloadavg()
    print(f"random QN1 track, {SPEED_KMH:g} km/h, 200 Hz output; {os.cpu_count()} cores, "
          f"load average {load0[0]:.2f} {load0[1]:.2f} at the start; malloc settings: {malloc}")
    goals = {"linear": 10000, "nonlinear": 600}
    for model in ("linear", "nonlinear"):
        r = whole_run_rtf(model)
        ref = scipy_rtf(model)
        print(f"{model:>9}: whole raildyn run {r['whole_rtf']:7.0f} x real time, {DURATION_S:g} s marginal over "
              f"{SHORT_S:g} s (goal {goals[model]} x; {r['whole_s']:.3f} s for {DURATION_S:g} s, "
              f"{r['whole_rtf_plain']:.0f} x); model alone {r['model_rtf']:7.0f} x")
        print(f"{'':>9}  by CPU time (what it costs without the wait for a core): whole run "
              f"{r['whole_rtf_cpu']:7.0f} x, model alone {r['model_rtf_cpu']:7.0f} x")
        print(f"{'':>9}  solve_ivp/NumPy {ref:8.1f} x ({SCIPY_SPAN_S[model]:g} s span): whole run "
              f"{r['whole_rtf'] / ref:,.0f} times faster, model alone {r['model_rtf'] / ref:,.0f} times")
    lim, us = nonlinear_limit_rtf()
    print(f"    limit (CPU time): non-linear {lim:7.0f} x (one right-hand side {us:.2f} us, 4 per RK4 step); "
          f"linear {linear_limit_rtf():7.0f} x (modal recursion + one output-map product)")
    sw = sweep()
    print(f"    sweep of {SWEEP_N} scenarios (seeds, both models, {SWEEP_DURATION_S:g} s each, one vehicle and "
          f"speed): {SWEEP_N / sw['warm_s']:.1f} scenarios/s in one process with the set-up reused "
          f"({sw['warm_s']:.2f} s); {SWEEP_N / sw['cold_s']:.1f}/s with it rebuilt each time "
          f"({sw['cold_s']:.2f} s); {SWEEP_N / sw['separate_s']:.2f}/s as separate raildyn run processes "
          f"({sw['separate_s']:.0f} s, {SEPARATE_RUNS} timed)")
    wall, cpu = startup_s()
    print(f"    fresh process start-up (import + load compiled kernels + tiny run), median of 3: {wall:.2f} s, "
          f"CPU {cpu:.2f} s (goal < 2 s)")
    load1 = os.getloadavg()
    print(f"    load average {load1[0]:.2f} {load1[1]:.2f} at the end")


if __name__ == "__main__":
    main()
