"""The ``warp-vortex`` command line."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import pathlib
import sys
import time

import numpy as np

from ..checks import at_least, positive_real
from ..io.files import check_output
from ..io.toml_input import check_keys
from .dispatch import dispatch
from .report import Report


def _add_scene_arguments(p: argparse.ArgumentParser, n=3, radius=10.0, stiffness=10.0, precision=True):
    from ..model.mobility import MODELS
    from ..model.scene import PRECISIONS

    g = p.add_argument_group("scene")
    g.add_argument("--n", type=int, default=n, help=f"number of spheres N (default {n})")
    g.add_argument("--radius", type=float, default=radius, help=f"ring radius R/a (default {radius:g})")
    g.add_argument("--stiffness", type=float, default=stiffness,
                   help=f"reduced trap stiffness K = K_r R / F_phi (default {stiffness:g})")
    g.add_argument("--mobility", choices=list(MODELS), default="rpy", help="hydrodynamic model (default rpy)")
    g.add_argument("--repulsion-strength", type=float, default=None,
                   help="repulsion prefactor W in F_phi a (default: gap ~1e-4 a at contact force F_phi)")
    g.add_argument("--repulsion-exponent", type=int, default=12, metavar="M",
                   help="exponent m of the repulsion W / (r - 2a)^m, an integer >= 2 (default 12); "
                        "the default W follows m")
    if precision:
        g.add_argument("--precision", choices=PRECISIONS, default="float64",
                       help="kernel precision (default float64)")


def _scene(args, **changes):
    """The Scene the scene options describe, with ``changes`` (e.g. n, stiffness) applied."""
    from ..model.scene import Scene

    fields = dict(n=args.n, radius=args.radius, stiffness=args.stiffness, mobility=args.mobility,
                  repulsion_strength=args.repulsion_strength, repulsion_exponent=args.repulsion_exponent,
                  precision=getattr(args, "precision", "float64"))
    return Scene(**{**fields, **changes})


DEFAULT_RTOL = 1e-8
"""Relative tolerance of the adaptive methods in ``run`` and ``cycle`` (atol = rtol / 100, in a)."""


def _tolerances(args) -> dict:
    """``rtol`` and ``atol`` for an adaptive ``--integrator``; none for a fixed-step one, which refuses ``--rtol``."""
    from ..engine.tableaus import TABLEAUS

    adaptive = args.integrator in TABLEAUS and TABLEAUS[args.integrator].adaptive
    if not adaptive:
        if args.rtol is not None:
            raise ValueError(f"--rtol is only for adaptive integrators (rk23, rk45, ros2), not {args.integrator!r}")
        return {}
    rtol = DEFAULT_RTOL if args.rtol is None else args.rtol
    return {"rtol": rtol, "atol": rtol * 1e-2}


def _run_as_sweep(args, scene, tolerances: dict) -> str:
    """The one-point sweep file (TOML text) that runs what ``run`` runs and stores its second-half means."""
    fields = {"n": scene.n, "radius": scene.radius, "stiffness": scene.stiffness, "mobility": scene.mobility,
              "repulsion_exponent": scene.repulsion_exponent, "precision": scene.precision}
    if args.repulsion_strength is not None:
        fields["repulsion_strength"] = args.repulsion_strength
    run = {"t_end": args.t_end, "integrator": args.integrator, "record_every": args.record_every,
           "device": args.device, **({} if args.dt is None else {"dt": args.dt}), **tolerances,
           **({} if args.checkpoint_every is None else {"checkpoint_every": args.checkpoint_every}),
           **({"record_from": args.record_from} if args.record_from else {})}
    tables = {"scene": fields,
              "ensembles": {"count": args.ensembles, "perturbation": "random", "amplitude": args.amplitude,
                            "seed": args.seed},
              "run": run, "analysis": {"compute": ["mean_frequency"], "start": 0.5 * args.t_end}}
    from ..analysis import frames_in_window
    from ..engine.simulate import step_plan

    frames, dtau = step_plan(args.t_end, args.dt, args.record_every)
    if frames_in_window(np.arange(frames + 1) * (dtau * args.record_every), 0.5 * args.t_end) < 2:
        del tables["analysis"]  # too few frames in the second half: no means, as without -o
    value = lambda v: f'"{v}"' if isinstance(v, str) else ("[" + ", ".join(map(value, v)) + "]"
                                                            if isinstance(v, list) else repr(v))
    return "# warp-vortex run, written as a one-point sweep\n" + "".join(
        f"[{name}]\n" + "".join(f"{k} = {value(v)}\n" for k, v in table.items()) for name, table in tables.items())


def _say_kept(checkpoint: str) -> None:
    """Tell (on stderr) that an interrupted command left its run so far in ``checkpoint``."""
    print(f"{checkpoint} keeps the run so far: the same command goes on from it", file=sys.stderr)


def _run(args) -> int:
    from ..analysis import frames_in_window, mean_frequency
    from ..device.evaluate import regular_frequency
    from ..engine.memory import memory_estimate, require_memory
    from ..engine.simulate import simulate
    from ..engine.trajectory import Status
    from ..model.scene import perturbed_clusters

    scene = _scene(args)
    tolerances = _tolerances(args)
    if args.checkpoint_every is not None:
        positive_real("--checkpoint-every", args.checkpoint_every, "the reduced time between checkpoints must be > 0")
        if not args.output:
            raise ValueError("--checkpoint-every needs -o OUT.h5: the checkpoints go beside it")
    if args.record_from != 0.0 and not 0.0 <= args.record_from <= 0.5 * args.t_end:
        raise ValueError(f"--record-from {args.record_from:g} is invalid: the means are over the second half, so "
                         f"frames must be kept from a reduced time in [0, t_end / 2 = {0.5 * args.t_end:g}]")
    out = Report("run", args.json)
    out.add(scene=scene.as_dict(), ensembles={"count": args.ensembles, "amplitude": args.amplitude, "seed": args.seed})
    out.line(f"scene: N={scene.n}  R/a={scene.radius:g}  K={scene.stiffness:g}  mobility={scene.mobility}  "
             f"W={scene.repulsion_strength:.4g}  m={scene.repulsion_exponent}  precision={scene.precision}")
    out.line(f"ensembles: {args.ensembles} regular clusters perturbed by {args.amplitude:g} (seed {args.seed})")
    start = time.perf_counter()
    if args.output:
        from ..experiments.sweeps import OtherSweepError, run_sweep
        from ..io.results import open_results

        check_output(args.output, "-o")
        try:
            report = run_sweep(_run_as_sweep(args, scene, tolerances), args.output, progress=not args.quiet)
        except OtherSweepError as err:
            raise ValueError(f"-o {args.output} was written by a run with other options (or by a sweep): "
                             f"remove it or choose another file\n{err}") from None
        except KeyboardInterrupt:
            from ..experiments.sweeps import unfinished_points

            for path in unfinished_points(args.output):
                _say_kept(path)
            raise
        if not report.computed:
            out.note(f"{args.output} already holds this run: nothing simulated, the numbers below are read from it")
        with open_results(args.output) as res:
            traj = res.trajectory(0).load()
    else:
        require_memory(memory_estimate(scene, args.ensembles, args.t_end, args.dt, args.integrator, args.record_every,
                                       args.record_from, args.device, analyses=("mean_frequency",)), "the run")
        initial = perturbed_clusters(scene, args.ensembles, args.amplitude, args.seed)
        traj = simulate(scene, initial, args.t_end, dt=args.dt, integrator=args.integrator,
                           record_every=args.record_every, device=args.device, progress=not args.quiet,
                           record_from=args.record_from, **tolerances)
    wall = time.perf_counter() - start
    per_ensemble = np.asarray(traj.steps)
    omega_n = regular_frequency(scene, device=args.device)
    averaged = frames_in_window(traj.t, 0.5 * args.t_end) >= 2
    omega = mean_frequency(traj, start=0.5 * args.t_end) if averaged else np.full(len(traj.status), np.nan)
    step_text = f"dtau={traj.dt:.6g}" if not tolerances else f"rtol={tolerances['rtol']:g}, adaptive"
    counts = f"{per_ensemble.min()}" if per_ensemble.min() == per_ensemble.max() else \
        f"{per_ensemble.min()}-{per_ensemble.max()}"
    cost = "" if args.output and not report.computed else (
        f" in {wall:.2f} s wall ({per_ensemble.sum() / wall:.3g} ensemble-steps/s incl. compile"
        f"{' and writing' if args.output else ''})")
    out.line(f"run: {counts} {traj.integrator} steps per ensemble ({step_text}) to tau={traj.t[-1]:g} "
             f"on {traj.provenance['device']}{cost}")
    out.line(f"Omega_N/Omega_1 of the regular cluster: {omega_n:.9f}")
    for e, (w, s, d, ft) in enumerate(zip(omega, traj.status, traj.min_distance, traj.fail_time)):
        speed = f"{w:.6f} Omega_1" if s == Status.OK else f"n/a (frozen at tau = {ft:.1f})"
        if s == Status.OK and not averaged:
            speed = f"n/a ({len(traj.t)} frames: raise --t-end or lower --record-every)"
        out.line(f"  ensemble {e}: mean angular velocity over the second half {speed}, "
                 f"smallest gap {d - 2:.3e} a, status {Status(s).name}")
    simulated = not (args.output and not report.computed)
    out.add(integrator=traj.integrator, dt=traj.dt, rtol=tolerances.get("rtol"), t_end=float(traj.t[-1]),
            device=traj.provenance["device"], steps_per_ensemble=per_ensemble,
            wall_time_s=wall if simulated else None,
            ensemble_steps_per_s=per_ensemble.sum() / wall if simulated else None, omega_n=omega_n,
            mean_frequency_from=0.5 * args.t_end,
            per_ensemble=[{"mean_frequency": w if s == Status.OK and averaged else None, "min_gap": d - 2,
                           "status": Status(s).name, "fail_time": ft}
                          for w, s, d, ft in zip(omega, traj.status, traj.min_distance, traj.fail_time)],
            output=args.output)
    if args.output and report.computed:
        out.note(f"wrote {args.output} (a one-point sweep file: warp-vortex show {args.output})")
    out.finish()
    return 0 if traj.ok.all() else 1


def _stability(args) -> int:
    from ..analysis.linear_stability import METHODS, TYPES, stability_many

    if args.method not in METHODS:
        raise ValueError(f"method = {args.method!r} is unknown; allowed: {', '.join(METHODS)}")
    model = args.mobility if args.method == "numeric" else "oseen without repulsion (analytic Jacobian)"
    out = Report("stability", args.json)
    out.add(mobility=model, method=args.method, radius=args.radius)
    if not args.scan:
        result = stability_many([_scene(args)], args.method, args.device)[0]
        out.line(f"N={args.n}  R/a={args.radius:g}  K={args.stiffness:g}  mobility={model}  "
                 f"method={args.method}  (rates in Omega_1, tolerance {result.tolerance:.2e})")
        for k, (lam, kind) in enumerate(zip(result.eigenvalues, result.types)):
            out.line(f"  {k:3d}  {lam.real:+.10e} {lam.imag:+.10e}i   type {kind}")
        out.line("counts: " + "  ".join(f"({t}) {c}" for t, c in result.counts.items()))
        out.add(n=args.n, stiffness=args.stiffness, tolerance=result.tolerance,
                eigenvalues=[{"real": lam.real, "imag": lam.imag, "type": str(kind)}
                             for lam, kind in zip(result.eigenvalues, result.types)], counts=dict(result.counts))
        out.finish()
        return 0
    if not 2 <= args.scan_n[0] <= args.scan_n[1]:
        raise ValueError(f"--scan-n {args.scan_n[0]} {args.scan_n[1]} is invalid: need 2 <= FROM <= TO")
    ns = range(args.scan_n[0], args.scan_n[1] + 1)
    ks = [float(k) for k in args.scan_k.split(",")]
    scenes = [_scene(args, n=n, stiffness=k) for n in ns for k in ks]
    results = stability_many(scenes, args.method, args.device)
    out.line(f"mode table  R/a={args.radius:g}  mobility={model}  method={args.method}")
    out.line(f"{'N':>3} {'K':>7} " + " ".join(f"{'(' + t + ')':>5}" for t in TYPES) + "   paper")
    rows = []
    for scene, res in zip(scenes, results):
        n = scene.n
        paper = (1, 1, 0, n - 1, n - 1) if n % 2 else (1, 2, 1, n - 2, n - 2)
        counts = tuple(res.counts.values())
        mark = "ok" if counts == paper else f"differs from {paper}"
        out.line(f"{n:3d} {scene.stiffness:7g} " + " ".join(f"{c:5d}" for c in counts) + f"   {mark}")
        rows.append({"n": n, "stiffness": scene.stiffness, "counts": dict(res.counts), "paper": dict(zip(TYPES, paper)),
                     "as_paper": counts == paper})
    out.add(mode_table=rows)
    out.finish()
    return 0


CYCLE_IDENTITY = ("n", "radius", "stiffness", "mobility", "repulsion_strength", "repulsion_exponent", "precision",
                  "ensembles", "amplitude", "seed", "t_end", "integrator", "rtol", "device")
"""The options of ``cycle`` that name its run: a checkpoint of other values is not resumed."""


def _cycle(args) -> int:
    if not args.output:
        return _cycle_run(args)
    from ..io.durable import exclusive

    check_output(args.output, "-o")
    with exclusive(args.output, args.command_line):
        return _cycle_run(args)


def _cycle_run(args) -> int:
    from ..engine.trajectory import Status
    from ..experiments.cycle_runs import limit_cycle_run
    from ..io import checkpoints
    from ..io.durable import describe_os_error

    scene = _scene(args)
    tolerances = _tolerances(args)
    options = {"integrator": args.integrator, **tolerances}
    checkpoint = resume = None
    if args.output:
        if pathlib.Path(args.output).exists():
            raise ValueError(f"-o {args.output} exists: cycle writes a new file (remove it or choose another name)")
        unfinished = f"{args.output}.unfinished"
        identity = json.dumps({name: getattr(args, name) for name in CYCLE_IDENTITY}
                              | ({"window_only": True} if args.window_only else {}))
        resume = checkpoints.load_checkpoint(unfinished, identity, scene)
        if resume is not None:
            print(f"resuming {unfinished}: tau 0..{resume.t[-1]:g} already computed",
                  file=sys.stderr if args.json else sys.stdout)
        checkpoint = checkpoints.keeper(unfinished, identity)
    try:
        result = limit_cycle_run(scene, count=args.ensembles, amplitude=args.amplitude, seed=args.seed,
                                 t_end=args.t_end, device=args.device, progress=not args.quiet,
                                 checkpoint=checkpoint, resume=resume, keep_transient=not args.window_only,
                                 **options)
    except KeyboardInterrupt:
        if args.output and os.path.exists(unfinished):
            _say_kept(unfinished)
        raise
    traj = result.traj
    out = Report("cycle", args.json)
    rtol_text = f" rtol={tolerances['rtol']:g}" if tolerances else ""
    out.line(f"N={scene.n}  R/a={scene.radius:g}  K={scene.stiffness:g}  mobility={scene.mobility}  "
             f"integrator={traj.integrator}{rtol_text}  tau 0..{traj.t[-1]:g}, cycle analysed from {result.start:g}"
             + (f" (frames kept from {traj.t[0]:g})" if traj.t[0] > 0 else ""))
    out.line(f"Omega_N/Omega_1 of the regular cluster: {result.omega_n:.6f}")
    out.line(f"cost: {result.wall_time:.2f} s wall, {int(traj.steps.sum())} accepted steps over the "
             f"{len(traj.steps)} ensembles")
    for text in result.table():
        out.line(text)
    out.add(scene=scene.as_dict(), integrator=traj.integrator, rtol=tolerances.get("rtol"), t_end=float(traj.t[-1]),
            frames_from=float(traj.t[0]), cycle_from=result.start, omega_n=result.omega_n,
            wall_time_s=result.wall_time, accepted_steps=int(traj.steps.sum()),
            per_ensemble=[{"cycle_type": str(result.cycle_type[e]), "mean_frequency": result.mean_frequency[e],
                           "velocity_range": result.velocity_range[e], "period": result.period[e],
                           "omega_star": result.omega_star[e], "harmonic_ratios": result.harmonic_ratios[e],
                           "transition_time": result.transition_time[e], "status": Status(traj.status[e]).name}
                          for e in range(len(result.periodic))], output=args.output)
    if args.output:
        try:
            result.write(args.output, f"# written by: {args.command_line}\n# (a limit-cycle run, not a sweep file)\n")
        except OSError as err:
            kept = f"the whole run is kept in {unfinished}" if checkpoint else "nothing is kept"
            raise ValueError(f"writing {args.output} failed ({describe_os_error(err)}); {kept}: run the same "
                             "command again to write it") from None
        checkpoints.remove_checkpoint(unfinished)
        out.note(f"wrote {args.output} (warp-vortex show {args.output})")
    out.finish()
    return 0 if traj.ok.all() else 1


def _items(value) -> list:
    """``"a,b"``, ``[a, b]`` or ``a`` (a command-line option or a TOML value) as a list."""
    if isinstance(value, str):
        return value.split(",")
    return value if isinstance(value, list) else [value]


def _ints(value):
    numbers = [float(x) for x in _items(value)]
    bad = [x for x in numbers if not x.is_integer()]
    if bad:
        raise ValueError(f"{bad[0]:g} is invalid here: expected whole numbers (e.g. 3,8,32 or 1e6)")
    return [int(x) for x in numbers]


def _strs(value):
    return [str(x) for x in _items(value)]


BENCH_DEFAULTS = {"n": "3,8,32", "ensembles": "1024", "precision": "float64", "mobility": "rpy", "repeats": 5,
                  "layout": "auto"}
"""What ``bench`` measures when neither an option nor the ``--config`` file says."""
BENCH_FLAGS = {"jax": False, "cupy": False, "numpy": True}
"""The peers ``bench`` times by default (``--jax``, ``--cupy``, ``--no-numpy``)."""


def _bench_config(path: str) -> dict:
    """The checked [bench] table of a TOML file."""
    from ..io.toml_input import load_toml

    table = load_toml(path, "--config")[1].get("bench")
    if not isinstance(table, dict):
        raise ValueError(f"--config {path} has no [bench] table")
    check_keys("bench", table, [*BENCH_DEFAULTS, *BENCH_FLAGS], path)
    for key in BENCH_FLAGS:
        if key in table and not isinstance(table[key], bool):
            raise ValueError(f"bench.{key} = {table[key]!r} in {path} is invalid: must be true or false")
    return table


def _bench(args) -> int:
    """Options given on the command line win over the --config file, which wins over BENCH_DEFAULTS."""
    from ..bench.harness import record_header, run_bench, write_record

    table = _bench_config(args.config) if args.config else {}
    value = {key: getattr(args, key) if getattr(args, key) is not None else table.get(key, default)
             for key, default in BENCH_DEFAULTS.items()}
    flags = {key: table.get(key, default) for key, default in BENCH_FLAGS.items()}
    if not isinstance(value["repeats"], int) or isinstance(value["repeats"], bool):
        raise ValueError(f"bench.repeats = {value['repeats']!r} in {args.config} is invalid: must be an integer >= 1")
    rows, on_row = [], None
    if args.output:
        check_output(args.output, "-o")
        header = {**record_header(args.device, value["repeats"]), "complete": False}

        def on_row(row):  # each row is kept as it is measured: an interrupted bench loses only the current one
            rows.append(row)
            write_record({**header, "rows": rows}, args.output)

    from ..io.durable import exclusive

    with exclusive(args.output, args.command_line) if args.output else contextlib.nullcontext():
        record = run_bench(device=args.device, threads=args.threads, ns=_ints(value["n"]),
                           es=_ints(value["ensembles"]), precisions=_strs(value["precision"]),
                           models=_strs(value["mobility"]), repeats=value["repeats"], layouts=_strs(value["layout"]),
                           jax_peer=args.jax or flags["jax"], cupy_peer=args.cupy or flags["cupy"],
                           numpy_peer=not args.no_numpy and flags["numpy"], on_row=on_row)
        if args.output:
            write_record({**record, "complete": True}, args.output)
            print(f"wrote {args.output}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="warp-vortex",
        description="Spheres circling in an optical vortex, coupled by hydrodynamics (Reichert & Stark 2004).",
    )
    from ..version import __version__

    parser.add_argument("--version", action="version", version=f"warp-vortex {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="simulate perturbed regular clusters (default: a small embedded scene)",
                         description="Simulate ensembles of perturbed regular clusters and print a summary. "
                                     "With no options: N=3, R/a=10, K=10, RPY, 4 ensembles, tau up to 1200 "
                                     "(through the transition, tau ~ 300-360, into the limit cycle: the means "
                                     "over the second half are the cycle's), adaptive rk45, CPU.")
    _add_scene_arguments(run)
    g = run.add_argument_group("run")
    g.add_argument("--ensembles", type=at_least(1), default=4, help="number of independent ensembles E (default 4)")
    g.add_argument("--amplitude", type=float, default=0.01,
                   help="random initial displacements: radial, relative to R, and angular, relative to "
                        "2 pi / N (default 0.01)")
    g.add_argument("--seed", type=at_least(0), default=0, help="random seed of the perturbations (default 0)")
    g.add_argument("--t-end", type=float, default=1200.0, help="reduced end time tau = Omega_1 t (default 1200)")
    g.add_argument("--dt", type=float, default=None,
                   help="reduced step, first trial step of adaptive methods (default pi/180: one degree of orbit)")
    g.add_argument("--integrator", default="rk45",
                   help="integration method: rk45 (default, adaptive), rk23, ros2, or fixed-step rk4, euler")
    g.add_argument("--rtol", type=float, default=None,
                   help="relative tolerance of adaptive methods (default 1e-8; atol = rtol / 100 in a)")
    g.add_argument("--record-every", type=at_least(1), default=10,
                   help="frames every record_every * dt in tau (fixed-step methods: steps between frames, dt "
                        "shortened so that whole blocks of frames end at --t-end) (default 10)")
    g.add_argument("--record-from", type=float, default=0.0, metavar="TAU",
                   help="keep (and store) only the frames from TAU on, at most t_end / 2 (the means are over the "
                        "second half): for many ensembles whose frames would not fit in memory (default 0: all)")
    g.add_argument("--device", default="cpu", help="Warp device, e.g. cpu or cuda:0 (default cpu)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.add_argument("--json", action="store_true",
                   help="print one JSON object with every number of the text (notes go to stderr)")
    g.add_argument("-o", "--output", default=None, metavar="OUT.h5",
                   help="also store the trajectories and the means in this HDF5 file, as a one-point sweep "
                        "(the same command again on it resumes; another run's file is refused)")
    g.add_argument("--checkpoint-every", type=float, default=None, metavar="TAU",
                   help="with -o: keep the run so far in OUT.h5.d/points/000000.unfinished every TAU, from which the "
                        "same command goes on after an interruption (default: the run goes in one piece)")
    run.set_defaults(func=_run)

    cyc = sub.add_parser("cycle", help="run perturbed regular clusters into the limit cycle and analyse it",
                         description="Limit cycle of perturbed regular clusters (the paper's sections 4-5): "
                                     "<Omega>, its range, the period, omega* and its harmonics, the "
                                     "transition time and the cycle type, per ensemble.")
    _add_scene_arguments(cyc)
    cyc.add_argument("--ensembles", type=at_least(1), default=1, help="number of ensembles (default 1)")
    cyc.add_argument("--amplitude", type=float, default=0.01,
                     help="initial perturbation: radial, relative to R, and angular, relative to 2 pi / N "
                          "(default 0.01)")
    cyc.add_argument("--seed", type=at_least(0), default=0, help="random seed (default 0)")
    cyc.add_argument("--t-end", type=float, default=None,
                     help="reduced end time, > 600: the cycle is analysed over the last 600 tau (default: "
                          "estimated transition time + 600, extended by 600 up to 4 times while an ensemble "
                          "is not yet periodic)")
    cyc.add_argument("--integrator", default="rk45", help="integration method (default rk45, adaptive)")
    cyc.add_argument("--rtol", type=float, default=None,
                     help="relative tolerance of adaptive methods (default 1e-8; atol = rtol / 100 in a)")
    cyc.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    cyc.add_argument("--quiet", action="store_true", help="no progress bar")
    cyc.add_argument("--json", action="store_true",
                     help="print one JSON object with every number of the text (notes go to stderr)")
    cyc.add_argument("--window-only", action="store_true",
                     help="keep (and store) only the frames of the analysed window, not the transient: for many "
                          "ensembles whose frames would not fit in memory; the transition time is then not "
                          "computed")
    cyc.add_argument("-o", "--output", default=None, metavar="OUT.h5",
                     help="also store the trajectories and every number printed in this new HDF5 results file; "
                          "the run so far is kept in OUT.h5.unfinished after every segment of 600 tau, and the "
                          "same command again goes on from it")
    cyc.set_defaults(func=_cycle)

    stab = sub.add_parser("stability", help="eigenvalues and mode types of a regular cluster",
                          description="Linear stability of the regular N-sphere cluster: eigenvalues "
                                      "(units Omega_1) and the counts of mode types (i)-(v).")
    _add_scene_arguments(stab, n=4, precision=False)  # the Jacobians are always float64
    stab.add_argument("--method", default="numeric",
                      help="numeric (default: the Jacobian of the scene's velocity field, in float64) or "
                           "oseen-analytic (Oseen without repulsion, whatever --mobility says)")
    stab.add_argument("--scan", action="store_true",
                      help="print the mode table over --scan-n and --scan-k instead (--n and --stiffness unused)")
    stab.add_argument("--scan-n", type=int, nargs=2, default=(2, 12), metavar=("FROM", "TO"),
                      help="range of N for --scan (default 2 12)")
    stab.add_argument("--scan-k", default="1,10,100", help="comma-separated K for --scan (default 1,10,100)")
    stab.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    stab.add_argument("--json", action="store_true", help="print one JSON object with every number of the text")
    stab.set_defaults(func=_stability)

    from . import experiment_commands, sweep_commands

    sweep_commands.add_commands(sub)
    experiment_commands.add_plot(sub)
    experiment_commands.add_animate(sub)
    experiment_commands.add_study(sub)

    bench = sub.add_parser("bench", help="measure ensemble-steps per second of the RK4 step and velocity kernel",
                           description="Throughput of the fused RK4 step and of one velocity evaluation, "
                                       "median of repeated synchronised launches, with the NumPy peer.")
    bench.add_argument("--n", default=None, help="comma-separated sphere counts (default 3,8,32)")
    bench.add_argument("--ensembles", default=None, help="comma-separated ensemble counts (default 1024)")
    bench.add_argument("--precision", default=None,
                       help="float64, float32 or both, comma-separated (default float64)")
    bench.add_argument("--mobility", default=None, help="comma-separated models (default rpy)")
    bench.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    bench.add_argument("--threads", type=int, default=None, help="CPU host threads (default: all cores)")
    bench.add_argument("--repeats", type=int, default=None, help="timed repetitions per row (default 5)")
    bench.add_argument("--no-numpy", action="store_true", help="skip the NumPy peer")
    bench.add_argument("--jax", action="store_true", help="also time the JAX peer (needs JAX installed)")
    bench.add_argument("--cupy", action="store_true",
                       help="also time the CuPy peer: the NumPy peer's code on CuPy arrays (needs CuPy and a GPU)")
    bench.add_argument("--layout", default=None,
                       help="kernel layouts, comma-separated (default auto): auto (what simulate runs: lanes or "
                            "registers by N, E and precision on CUDA; on the CPU packed at every N with none, oseen "
                            "and rpy, registers with the others for N <= 16, else arrays), registers (N <= 16), "
                            "packed (CPU, RK4: several ensembles a thread in SIMD lanes), "
                            "arrays (the general tableau kernel), lanes (one thread per sphere, several for a small "
                            "batch on CUDA); e.g. auto,registers")
    bench.add_argument("--config", default=None,
                       help="TOML file with a [bench] table (n, ensembles, precision, mobility, repeats, layout, "
                            "jax, cupy, numpy: true or false), e.g. sweeps/bench.toml; options given on the "
                            "command line win over it, and --jax, --cupy, --no-numpy over its peer switches")
    bench.add_argument("-o", "--output", default=None, help="write the record (HDF5 for .h5, .hdf5, .nc; else JSON)")
    bench.set_defaults(func=_bench)
    return parser


def main(argv=None) -> int:
    return dispatch(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
