"""Command-line interface: a thin layer over the library.

Library errors (:class:`UprightError`) become one-line messages with exit status 2.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import re
import signal
import sys
from pathlib import Path

import click

from . import __version__
from .errors import UprightError


#: What a terminal would act on instead of showing: C0 controls (ESC starts the sequences that
#: clear the screen or set the window title), DEL, C1 controls (a one-byte CSI among them) and
#: the Unicode controls that reorder the text shown (bidirectional overrides and isolates).
_UNSAFE = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def terminal_safe(text, lines: bool = False) -> str:
    """``text`` as it may reach a terminal: every control character written as its escape
    (``\\x1b``, ``\\n``, ``\\u202e``), so a user's string (a description, an object's name, a
    run id, an error naming a file) is shown, never obeyed. lines=True: newlines are kept
    (a multi-line table or summary; the strings in it were made safe one by one)."""
    def escape(m: re.Match) -> str:
        c = m.group()
        if c == "\n" and lines:
            return c
        return repr(c)[1:-1] if ord(c) < 0x100 else f"\\u{ord(c):04x}"

    return _UNSAFE.sub(escape, str(text))


def _echo(text="", err: bool = False, lines: bool = False) -> None:
    """click.echo of :func:`terminal_safe` text; lines=True for a table or a block whose
    newlines are the CLI's own."""
    click.echo(terminal_safe(text, lines=lines), err=err)


class UserError(click.ClickException):
    """A problem with the user's input: one line on stderr, exit status 2."""

    exit_code = 2

    def show(self, file=None):
        click.echo(f"Error: {terminal_safe(self.format_message())}", err=True, file=file)


def translate_errors(f):
    """Turn library errors raised by a command into :class:`UserError`."""

    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        try:
            return f(*args, **kwargs)
        except UprightError as exc:
            raise UserError(str(exc)) from None

    return wrapper


def _table(rows: list[dict]) -> str:
    import pandas as pd

    if not rows:
        return "  (none)"
    safe = [{terminal_safe(k): terminal_safe(v) if isinstance(v, str) else v for k, v in r.items()} for r in rows]
    return pd.DataFrame(safe).to_string(index=False)


def _dumps(o) -> str:
    """Strict JSON (no NaN/Infinity, which JSON does not have): non-finite numbers become null."""
    from .log import json_safe

    return json.dumps(json_safe(o), indent=2, allow_nan=False)


def _vec(v, scale: float = 1.0, digits: int = 4) -> str:
    return "(" + ", ".join(f"{x * scale + 0.0:.{digits}f}" for x in v) + ")"


class OneLineErrors(click.Group):
    """Reports every usage error (bad option, bad value) as one line with exit status 2,
    instead of click's usage block."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        # commands ignore SIGINT while they finish after an interruption; a caller running main()
        # in-process gets its handler back
        previous = signal.getsignal(signal.SIGINT)
        try:
            return self._main(args, prog_name, complete_var, standalone_mode, **extra)
        finally:
            if previous is not None:
                try:
                    signal.signal(signal.SIGINT, previous)
                except ValueError:  # not the main thread
                    pass

    def _main(self, args, prog_name, complete_var, standalone_mode, **extra):
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.ClickException as exc:
            ctx = getattr(exc, "ctx", None)
            where = f"{ctx.command_path}: " if ctx is not None and isinstance(exc, click.UsageError) else ""
            click.echo(f"Error: {where}{terminal_safe(exc.format_message())}", err=True)
            sys.exit(exc.exit_code)
        except click.Abort as exc:
            if isinstance(exc.__cause__, KeyboardInterrupt) or isinstance(exc.__context__, KeyboardInterrupt):
                _exit_interrupted()
            click.echo("Aborted!", err=True)
            sys.exit(1)
        except KeyboardInterrupt:
            _exit_interrupted()
        except Exception as exc:  # a bug, not bad input: one line unless debugging
            if os.environ.get("UPRIGHT_DEBUG"):
                raise
            first = terminal_safe((str(exc).splitlines() or [""])[0][:300])
            click.echo(f"Error: internal error: {type(exc).__name__}: {first} "
                       "(a bug in upright; rerun with UPRIGHT_DEBUG=1 for the traceback and report it)", err=True)
            sys.exit(1)
        if standalone_mode:
            sys.exit(rv if isinstance(rv, int) else 0)
        return rv


def _ignore_sigint() -> None:
    """Let what follows an interruption (a summary, a message) reach the terminal whole."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        pass


def _exit_interrupted():
    _ignore_sigint()
    click.echo("interrupted", err=True)
    sys.exit(130)


class OptionType(click.ParamType):
    """A run option's command-line type: the word is read by :meth:`Option.parse` and checked
    by the option's own bounds (:data:`upright_cli.sim.options.OPTIONS`), so the command line
    refuses exactly what the Python API and campaigns refuse."""

    def __init__(self, option):
        self.option_name = option.name  # looked up when used: the table is the one place
        self.name = {"goal": "dx,dy,dz", "latency": "none|measured|SECONDS", "integer": "INTEGER"}.get(option.kind, "FLOAT")

    def convert(self, value, param, ctx):
        option = OPTIONS[self.option_name]
        v = option.parse(value)
        problem = option.problem(v)
        if problem:
            self.fail(problem, param, ctx)
        return v


from .disturbances import NOMINAL  # noqa: E402 (the disturbance options, listed once there)
from .vocabulary import LONGEST_RUN_S  # noqa: E402 (beside the table it bounds)


def _option_table():
    from .sim.options import OPTIONS, SimOptions, cli_flags

    defaults = {f.name: f.default for f in dataclasses.fields(SimOptions)}
    return OPTIONS, defaults, cli_flags


OPTIONS, _DEFAULTS, cli_flags = _option_table()


def run_option(name: str, *, help: str | None = None, **extra):
    """The click option of the run option ``name``: flags, type, default and help all from its
    one declaration (:data:`OPTIONS`); the bounds are appended to the help text."""
    o, default = OPTIONS[name], _DEFAULTS[name]
    flags = cli_flags(name)
    text = help or o.help
    kw: dict = {"default": default, "help": text}
    if o.kind == "flag":
        kw["is_flag"] = True
    elif o.kind == "choice":
        kw["type"] = click.Choice(list(o.options()))
    elif o.kind in ("number", "integer", "latency", "goal"):
        kw["type"] = OptionType(o)
        if o.kind == "goal":
            kw["help"] = f"{text} Each component within ±{o.hi:g} {o.unit}."
        else:
            kw["help"] = f"{text} Range: {o.range_text() if o.kind != 'integer' else f'[{o.lo:g}, {o.hi:.0f}]'}."
    elif o.kind == "path" and name in ("config_path", "scenario"):
        kw["type"] = click.Path(dir_okay=False)
    elif name == "out":
        kw["type"] = click.Path(file_okay=False)
    if name == "robot":
        kw["metavar"] = "FILE|NAME"
    if o.kind == "goal" and default is not None:  # shown and typed as on the command line
        kw["default"] = o.text(default)
    if o.kind == "goal":
        kw["metavar"] = "DX,DY,DZ"
    if default is not None and o.kind != "flag":
        kw["show_default"] = True
    kw.update(extra)
    return click.option(*flags, name, **kw)


GOAL = OptionType(OPTIONS["goal"])
SOLVER_CHOICE = click.Choice(list(OPTIONS["solver"].options()))
MODE_CHOICE = click.Choice(list(OPTIONS["mode"].options()))
ROBOT_OPTION = run_option("robot")
#: The options of ``upright sim`` beyond :func:`run_options`, in the order --help lists them.
SIM_OPTIONS = ("task", "duration", "out", "name", "seed", "mu_noise", "latency", "compensate_latency", *NOMINAL,
               "physics", "gui", "realtime")


#: Most SQP iterations ``upright plan`` runs.
MAX_ITERATIONS = 1000


def named_options(names):
    """A decorator adding the run options ``names`` (:func:`run_option`), in that order in --help."""
    def wrap(f):
        for name in reversed(names):
            f = run_option(name)(f)
        return f
    return wrap


#: The options that define a controller run, shared by ``plan`` and ``sim``.
run_options = named_options(("robot", "arrangement", "mode", "goal", "solver", "config_path", "scenario"))


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="upright")
def main():
    """upright: plan and simulate a mobile manipulator that balances objects on its tray.

    Arrangement files (arrangements/*.yaml) describe the objects on the tray; see
    `upright inspect FILE` for what the tool makes of one.
    """


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of tables.")
@translate_errors
def inspect(file, as_json):
    """Show the objects and contacts of an arrangement FILE.

    Objects: mass [kg], CoM [m] and inertia about the CoM [kg m²] in the tray frame, parent.
    Contacts: pair, contact points [m] (after the support inset), normal, mu and mu after
    the margin. Balancing: how full and robust mode enter the MPC's QP (wrench-cone facet rows,
    or contact-force variables and why).
    """
    from .arrangement import load_arrangement
    from .balancing import balancing_constraints, com_box_warnings, formulation_of
    from .friction import level_balance

    arr = load_arrangement(file)
    level = level_balance(arr)
    boxed = level.balanceable and any(b.com_box is not None for b in arr.bodies)
    for w in [*arr.warnings, *(com_box_warnings(arr, balancing_constraints(arr, "robust")) if boxed else [])]:
        _echo(f"warning: {w}", err=True)
    objects = [
        {"name": b.name, "shape": b.shape, "mass": b.mass, "parent": b.parent, "fixture": b.fixture,
         "com": b.com_e.tolist(), "inertia": b.inertia_e.tolist(),
         "com_box": None if b.com_box is None else b.com_box.tolist()}
        for b in arr.bodies
    ]
    contacts = [
        {"between": [c.first, c.second], "points": c.points_inset.tolist(), "points_raw": c.points.tolist(),
         "normal": c.normal.tolist(), "mu": c.mu, "mu_after_margin": c.mu - c.mu_margin, "support_inset": c.inset}
        for c in arr.contacts
    ]
    balancing = {mode: formulation_of(arr, mode) for mode in ("robust", "full")} if level.balanceable else {}
    if as_json:
        click.echo(_dumps({"arrangement": arr.name, "description": arr.description,
                               "objects": objects, "contacts": contacts,
                               "balanceable": level.balanceable, "reason": level.reason or None,
                               "balancing": balancing}))
        return
    _echo(f"{arr.name}: {arr.description}".rstrip(": "))
    click.echo("\nObjects (tray frame)")
    click.echo(_table([
        {"name": o["name"], "shape": o["shape"], "mass [kg]": f"{o['mass']:.4g}", "parent": o["parent"]
         + (" (fixture)" if o["fixture"] else ""), "CoM [mm]": _vec(o["com"], 1e3, 1),
         "inertia diag [kg mm²]": _vec([o["inertia"][i][i] for i in range(3)], 1e6, 1),
         "off-diag (xy, xz, yz)": _vec([o["inertia"][0][1], o["inertia"][0][2], o["inertia"][1][2]], 1e6, 1)}
        for o in objects
    ]))
    click.echo("\nContacts (points after the support inset, tray frame)")
    rows = []
    for c in contacts:
        for i, p in enumerate(c["points"]):
            first = i == 0
            rows.append({"between": "-".join(c["between"]) if first else "", "point [mm]": _vec(p, 1e3, 1),
                         "normal": _vec(c["normal"], 1, 3) if first else "",
                         "mu": f"{c['mu']:.3g}" if first else "",
                         "mu - margin": f"{c['mu_after_margin']:.3g}" if first else ""})
    click.echo(_table(rows))
    _echo("\nbalanceable at rest on a level tray: " + ("yes (with enough friction; see `upright min-friction`)"
                                                     if level.balanceable else f"NO - {level.reason}"), lines=True)
    for o in objects:
        if o["com_box"] is not None:
            _echo(f"CoM box of {o['name']}: ±{_vec(o['com_box'], 1e3, 1)} mm about its CoM, in its frame; full and "
                  "robust balancing hold at the box's 8 corners")
    for mode, f in balancing.items():
        loops = f" and {f['loop_variables']} loop-wrench variables per node (a loop of contacts)" if f["loop_variables"] else ""
        _echo(f"{mode} balancing in the QP: " + (f"wrench-cone facets, {f['facet_rows']} rows{loops}, no force variables"
                                                 if f["formulation"] == "cone" else
                                                 f"{f['force_variables']} contact-force variables ({f['why']})"))


@main.command("min-friction")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--cone", type=click.Choice(["pyramid", "exact"]), default="pyramid", show_default=True,
              help="Friction cone: the inner pyramid (as in the paper and robust mode) or exact "
                   "circular cones (a second-order cone program).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
@translate_errors
def min_friction(file, cone, as_json):
    """Minimum statically-feasible friction coefficients of an arrangement FILE.

    The smallest coefficient of every contact pair for which some tray tilt (roll, pitch)
    balances all objects at rest — what `--constraints robust` plans with. 0 whenever all
    support planes are parallel.
    """
    from .arrangement import load_arrangement
    from .friction import minimum_friction

    arr = load_arrangement(file)
    res = minimum_friction(arr, cone)
    finite = math.isfinite(res.mu_min)
    num = lambda x: x if math.isfinite(x) else None  # noqa: E731  JSON has no inf/nan
    if as_json:
        click.echo(_dumps({
            "arrangement": arr.name,
            "cone": cone,
            "mu_min": num(res.mu_min),
            "tilt_deg": {"roll": num(math.degrees(res.roll)) if finite else None,
                         "pitch": num(math.degrees(res.pitch)) if finite else None},
            "contacts": [{"between": [c.first, c.second], "mu": c.mu, "mu_min": num(m)}
                         for c, m in zip(arr.contacts, res.mu_per_contact)],
            "feasible_with_measured_mu": res.feasible_with_measured_mu,
            "balanceable": res.balanceable,
            "reason": res.level.reason or None,
        }))
        return
    _echo(f"{arr.name}: minimum statically-feasible friction ({cone} cones)")
    if not res.balanceable:
        _echo(f"NOT balanceable on a level tray at any mu: {res.level.reason}. The values below hold only "
                   "with the tray already tilted as shown (an object on one edge is then balanced, but unstably).")
    click.echo(_table([{"between": c.label, "measured mu": f"{c.mu:.4g}", "minimum mu": f"{m:.4f}"}
                       for c, m in zip(arr.contacts, res.mu_per_contact)]))
    if finite:
        click.echo(f"tray tilt: roll {math.degrees(res.roll) + 0.0:.3f} deg, pitch {math.degrees(res.pitch) + 0.0:.3f} deg")
    else:
        click.echo("no friction coefficient balances this arrangement at rest at any tilt below 90 deg")
    if res.feasible_with_measured_mu and not res.balanceable:
        click.echo("balanced at rest with the measured mu: only on the tilted tray, never placed on the level one")
    elif res.feasible_with_measured_mu:
        click.echo("balanced at rest with the measured mu: yes")
    else:
        click.echo("balanced at rest with the measured mu: NO - the measured friction cannot hold this "
                   "arrangement still at any tilt")


@main.command("robot")
@ROBOT_OPTION
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of tables.")
@translate_errors
def robot_cmd(robot, as_json):
    """The robot as upright builds it: joints and limits, home, the tray at home, collision spheres.

    The tray pose is that of frame e (the tray's top centre) at the home configuration, in the
    base's frame (the world, for a fixed base) and in the world; rpy is the tray's orientation
    in the base frame.
    """
    from .robot import shared_robot
    from .robot import describe

    d = describe(shared_robot(robot))
    if as_json:
        click.echo(_dumps(d))
        return
    _echo(f"robot: {d['name']} ({d['file']}), {d['base']} base, {d['nq']} joints")
    if d["description"]:
        _echo(f"  {d['description']}")
    _echo(f"arm: {d['arm']['urdf']}, root {d['arm']['root']}, flange {d['arm']['flange']}")
    _echo(f"URDF: {d['urdf']}")
    _echo(_table([{"joint": j["name"], "type": j["type"], "position": f"[{j['position'][0]:g}, {j['position'][1]:g}]",
                        "velocity": f"{j['velocity']:g}", "acceleration": f"{j['acceleration']:g}",
                        "jerk": f"{j['jerk']:g}", "home": f"{h:.4f}"} for j, h in zip(d["joints"], d["home"])]), lines=True)
    t = d["tray_at_home"]
    _echo(f"tray at home: {_vec(t['position_base'])} m in the base frame, {_vec(t['position_world'])} m in the world, "
               f"rpy {_vec(t['rpy_deg'], digits=3)} deg")
    _echo("collision spheres:")
    _echo(_table([{"sphere": s["name"], "link": s["link"], "offset [m]": _vec(s["offset"]),
                        "radius [m]": f"{s['radius']:g}", "centre at home [m]": _vec(s["position_world_at_home"])}
                       for s in d["spheres"]]), lines=True)


@main.command()
@run_options
@click.option("--iterations", default=50, show_default=True, type=click.IntRange(1, MAX_ITERATIONS),
              help="Maximum SQP iterations.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Write EE position, tray tilt and contact forces over the horizon to this PNG.")
@run_option("task", help="Task file to plan for instead of --goal: its reference over the horizon from t = 0 "
           "(docs/design.md §Tasks).")
@click.option("--export", "export_path", type=click.Path(dir_okay=False), default=None,
              help="Write the planned joint path (t, q and v of every joint every 10 ms) to this CSV, a task for "
                   "`upright sim --task`.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@translate_errors
def plan(robot, arrangement, mode, goal, solver, config_path, scenario, iterations, task, plot_path, export_path, as_json):
    """Plan from the home configuration to a goal by SQP run to convergence.

    Prints the planned EE path: final distance to the goal, peak EE speed and acceleration,
    the largest balancing violation and the largest tray tilt over the horizon. Exit status 0
    when a plan was computed, converged or not (--json's "converged" says which): a plan that
    stopped at the --iterations limit is still the last iterate, and a warning on stderr says
    what to try (more --iterations, a nearer goal). Bad input: exit status 2.
    """
    from .planning import plan_from_home

    for flag, path in (("--plot", plot_path), ("--export", export_path)):
        if path:
            folder = Path(path).resolve().parent
            if not folder.is_dir():
                raise UserError(f"{flag} {path}: directory '{folder}' does not exist")
            if Path(path).is_dir():
                raise UserError(f"{flag} {path}: is a directory")
    summary, plan_, mpc = plan_from_home(arrangement, mode, goal, solver, config_path, scenario, iterations, robot=robot,
                                         task=task)
    if plot_path:
        from .planning import draw_plan, plan_drawing

        draw_plan(plan_drawing(mpc, plan_, None if task else goal), plot_path)
        summary["plot"] = plot_path
    if export_path:
        from .planning import export_plan

        export_plan(mpc, plan_, export_path)
        summary["export"] = export_path
    if as_json:
        click.echo(_dumps(summary))
        if not summary["converged"]:
            _echo(_not_converged(summary, iterations), err=True)
        return
    _echo(f"{summary['robot']} / {summary['arrangement']} / {summary['constraints']} / goal {summary['goal']} / {summary['solver']}")
    _echo(f"  converged: {summary['converged']} after {summary['iterations']} SQP iterations")
    _echo(f"  final distance to goal: {summary['final_distance_m']:.4f} m (from {summary['initial_distance_m']:.4f} m)")
    _echo(f"  peak EE speed {summary['peak_speed_mps']:.3f} m/s, peak EE acceleration {summary['peak_accel_mps2']:.3f} m/s^2")
    _echo(f"  max tray tilt {summary['max_tilt_deg']:.2f} deg")
    fmin = summary["friction_min"]
    _echo(f"  max balancing equality residual {summary['balance_eq_max']:.2e}, min friction-row value "
               + (f"{fmin:.2e}" if fmin is not None else f"n/a ({summary['constraints']} mode has no friction rows)")
               + f", max constraint violation {summary['violation']:.2e}")
    if plot_path:
        _echo(f"  plot: {plot_path}")
    if export_path:
        _echo(f"  joint path: {export_path} (replay it with `upright sim --task {export_path}`)")
    if not summary["converged"]:
        _echo(_not_converged(summary, iterations), err=True)


def _not_converged(summary: dict, iterations: int) -> str:
    """What to try when the SQP stopped at its iteration limit."""
    more = f"more iterations (--iterations {min(4 * iterations, MAX_ITERATIONS)}) or " if iterations < MAX_ITERATIONS else ""
    return (f"warning: the plan did not converge in {summary['iterations']} SQP iterations (the limit, --iterations "
            f"{iterations}); the plan above is the last iterate. Try {more}a nearer goal (--goal)")


#: The options of ``upright sim`` beyond :func:`run_options` (:data:`SIM_OPTIONS`).
sim_options = named_options(SIM_OPTIONS)


@main.command()
@run_options
@sim_options
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@translate_errors
def sim(as_json, **options):
    """Closed-loop PyBullet simulation of the balancing MPC, logged to an MCAP file.

    The robot starts at home with the objects at rest on the tray and moves the tray toward
    the goal. At the end: max error per object [mm], dropped objects, distance to the goal,
    compute time per update and simulated/wall seconds. Ctrl-C stops early and keeps the log.
    """
    from .sim import SimOptions, Simulation

    if options.get("task") and click.get_current_context().get_parameter_source("duration").name == "DEFAULT":
        from .tasks.files import default_duration, load_task

        options["duration"] = default_duration(load_task(options["task"]))
    opt = SimOptions(**options)
    if opt.realtime:
        from .runtime.realtime import run_realtime

        early = []
        _echo(f"running in real time: {opt.duration:g} s of robot server and controller...", err=True)
        summary = run_realtime(opt)
    else:
        simulation = Simulation(opt)  # bad input fails here, before any progress output
        early = list(simulation.warnings)
        for w in early:  # before a long run, not after it
            _echo(f"warning: {w}", err=True)
        steps = int(round(opt.duration / opt.control_period))
        with click.progressbar(length=steps, label="simulating", file=sys.stderr, show_eta=False) as bar:
            last = [0]

            def progress(t):
                n = int(round(t / opt.control_period))
                bar.update(n - last[0])
                last[0] = n

            summary = simulation.run(on_progress=progress)
    if summary.interrupted:  # the log is complete; let the summary reach the terminal whole
        _ignore_sigint()
    for w in summary.warnings + _fallback_warning(summary):
        if w not in early:
            _echo(f"warning: {w}", err=True)
    if as_json:
        click.echo(_dumps(summary.as_dict()))  # the one summary model's layout, warnings included
    else:
        _echo(f"log: {summary.log}")
        _echo(_table([{"object": n, "max error [mm]": f"{e * 1e3:.2f}", "dropped": "yes" if n in summary.dropped else "no"}
                           for n, e in summary.max_error_m.items()]), lines=True)
        end = "the task's end" if summary.task else "goal"
        _echo(f"distance to {end}: {summary.goal_distance_m:.3f} m")
        _echo(_compute_line(summary))
        from .disturbances import Disturbances

        dist, nominal = summary.disturbances or {}, Disturbances().as_dict()
        on = {k: v for k, v in dist.items() if k in nominal and v != nominal[k]}
        if on:
            m = dist["measured"]
            _echo("disturbances: " + ", ".join(f"{k} {v:g}" for k, v in on.items())
                       + (f"; measured EE vibration {m['ee_hp_accel_rms_mps2']:.3g} m/s^2 RMS at base speed "
                          f"{m['base_speed_rms_mps']:.3g} m/s RMS ({m['ee_hp_accel_rms_per_base_speed']:.3g} per m/s)"
                          if "vibration_mps2" in on else ""))
        _echo(f"simulated {summary.sim_s:.2f} s in {summary.wall_s:.2f} s wall"
                   + (" (interrupted)" if summary.interrupted else ""))
        if summary.realtime:
            rt = summary.realtime
            _echo(f"real time: update period median {rt['period_ms']['median']:.2f} ms (p99 "
                  f"{rt['period_ms']['p99']:.2f}), {rt['deadline_misses']} of {rt['updates']} deadlines missed; state "
                  f"age p99 {rt['state_age_ms']['p99']:.2f} ms; command gaps p99 {rt['command_gaps_ms']['p99']:.2f} ms; "
                  f"watchdog stops {rt['watchdog_stops']}")
        if summary.task:
            _echo(_task_line(summary.task))
        sc = summary.scenario or {}
        for n, d in sc.get("obstacle_clearance_m", {}).items():
            if d is not None:
                _echo(f"obstacle {n}: closest robot collision sphere {d * 1e3:.1f} mm away (negative: overlap)")
        for n, p in sc.get("projectiles", {}).items():
            react = "never" if p["reaction_time_s"] is None else f"{p['reaction_time_s']:.2f} s after first sighting"
            _echo(f"projectile {n}: would have hit a still robot {react}; penetration initial "
                       f"{p['penetration_initial_m'] * 1e3:.0f} mm, actual {p['penetration_actual_m'] * 1e3:.0f} mm; "
                       + ("HIT the tray or objects" if p["hit_tray_or_objects"] else "missed the tray and objects"))
    if summary.interrupted:
        raise click.exceptions.Exit(130)


def _task_line(task: dict) -> str:
    """The summary's task line: progress, completion and the tracking error [mm] (and [rad])."""
    done = task["time_to_complete_s"]
    parts = [f"task {task['name']} ({task['kind']})"]
    if "waypoints" in task:
        parts.append(f"{task['waypoints_reached']} of {task['waypoints']} waypoints")
    parts.append("not complete" if done is None else f"complete at {done:.2f} s")
    for key, unit, scale in (("tracking_error_m", "mm", 1e3), ("tracking_error_rad", "rad", 1.0)):
        e = task.get(key)
        if e:
            parts.append(f"tracking error mean {e['mean'] * scale:.3g} / p95 {e['p95'] * scale:.3g} / max "
                         f"{e['max'] * scale:.3g} {unit}")
    return "; ".join(parts)


def _compute_line(summary) -> str:
    """The summary's compute-time line: the first min(simulated time, COMPUTE_WINDOW_S) seconds
    (the paper's window) and the whole run [ms], and what became of the updates."""
    from .sim import COMPUTE_WINDOW_S

    c, ca = summary.compute_ms, summary.compute_ms_all
    window = min(summary.sim_s, COMPUTE_WINDOW_S)
    fell_back = f", {summary.fallback_updates} fell back to another solver" if summary.fallback_updates else ""
    return (f"compute per update, first {window:.3g} s: mean {c['mean']:.2f} ms, p95 {c['p95']:.2f} ms, "
            f"max {c['max']:.2f} ms; whole run: mean {ca['mean']:.2f} ms, max {ca['max']:.2f} ms "
            f"({summary.updates} updates, {summary.failed_updates} failed{fell_back})")


def _fallback_warning(summary) -> list[str]:
    """A warning when updates fell back: their QP was solved by another solver after the
    chosen one failed, so they took two solves and the chosen solver is not what ran."""
    n = summary.fallback_updates
    if not n:
        return []
    return [f"{n} of {summary.updates} updates fell back to another QP solver after the chosen one failed "
            "(their compute times include both solves; the log's /mpc/stats 'fallback' marks them)"]


@main.command()
@click.argument("directory", type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the per-run table as JSON records.")
@translate_errors
def report(directory, as_json):
    """Analyse every run log under DIRECTORY (recursively) into DIRECTORY/report/.

    Writes summary.csv (one row per run), the paper's Fig. 5 (fig5.png: object error and
    compute time per arrangement, bars by goal and mode, free-space runs only), Fig. 7 for
    runs with a thrown ball, and a self-contained index.html, and prints the summary grouped
    by scenario x controller configuration x duration x arrangement x goal x mode (runs of
    different scenarios, configurations or durations are never averaged together).
    Unreadable, partial or malformed logs, symbolic links (never followed) and special files
    are listed as skipped with the reason. Exit status 2, with nothing written, when no log
    is usable or when DIRECTORY/report or a file in it is a symbolic link (the report
    refuses to write through one).
    """
    from .report import NoRunsError, write_report

    try:
        rep = write_report(directory)
    except NoRunsError as exc:
        for f, reason in exc.skipped:
            _echo(f"skipped {f}: {reason}", err=True)
        raise
    if as_json:
        click.echo(rep.runs.to_json(orient="records", indent=2))
    else:
        from .report.tables import without_unswept

        t = without_unswept(rep.table).copy()
        for c in t.columns:
            if t[c].dtype.kind == "f":
                t[c] = t[c].map(lambda x: f"{x:.3g}")
            else:  # names from the logs: shown, not obeyed
                t[c] = t[c].map(lambda x: terminal_safe(x) if isinstance(x, str) else x)
        t.columns = [terminal_safe(c) for c in t.columns]
        _echo(t.to_string(index=False), lines=True)
        _echo(f"\n{len(rep.runs)} runs; written: " + ", ".join(str(p) for p in rep.files.values()), lines=True)
    for f, reason in rep.skipped:
        _echo(f"skipped {f}: {reason}", err=True)
    for w in rep.warnings:
        _echo(f"warning: {w}", err=True)


@main.command()
@click.argument("log", type=click.Path(dir_okay=False))
@click.option("--save", type=click.Path(dir_okay=False), default=None,
              help="Write a Rerun recording (.rrd) instead of (or, with --spawn, as well as) opening a viewer.")
@click.option("--spawn/--no-spawn", default=None,
              help="Open the Rerun viewer [default: when a display is available; otherwise save LOG.rrd].")
@translate_errors
def replay(log, save, spawn):
    """Show a run LOG (.mcap) in Rerun: robot, tray and objects moving over time, the EE path,
    goal and obstacles, and plots of object error, compute time and slack."""
    from .replay import replay as replay_run

    out = replay_run(log, save=save, spawn=spawn)
    if out:
        _echo(f"wrote {out}")


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--out", "-o", default="runs", show_default=True, type=click.Path(file_okay=False),
              help="Root directory; the campaign's runs go to OUT/<campaign name>/.")
@click.option("--jobs", "-j", default=None, type=click.IntRange(1, 256), help="Parallel runs [default: the core count].")
@click.option("--dry-run", is_flag=True, help="List the runs and whether each is already complete, then stop.")
@click.option("--engine", type=click.Choice(["local", "ray"]), default="local", show_default=True,
              help="Where the runs execute: worker processes here, or Ray tasks (needs the ray extra).")
@click.option("--address", default=None,
              help="With --engine ray: the cluster to join (auto, or ray://host:port) [default: start a local "
                   "Ray instance on --jobs CPUs].")
@translate_errors
def campaign(file, out, jobs, dry_run, engine, address):
    """Run a campaign FILE: a grid of simulations (arrangements x modes x goals x repeats).

    Runs whose logs are complete are skipped, so an interrupted campaign resumes where it
    stopped. A failed run is reported and the others go on (exit status 1 if any failed).
    """
    from .campaign import CampaignInterrupted, campaign_lock, load_campaign, log_state, run_campaign

    spec, runs = load_campaign(file, out)
    if dry_run:
        def status(r) -> str:
            if r.invalid:
                return "invalid"
            state = log_state(r)  # a link or special file is never read through, never overwritten
            return {"complete": "yes", "missing": "no", "stale": "no (options changed)"}.get(state, state)

        _echo(_table([{"run": r.run_id, "complete": status(r)} for r in runs]), lines=True)
        bad = [r for r in runs if r.invalid]
        for r in bad:
            _echo(f"invalid: {r.run_id}: {r.invalid}", err=True)
        if bad:  # a dry run is a check: its findings are bad input
            raise UserError(f"{file}: {len(bad)} of {len(runs)} runs are invalid (listed above)")
        return
    if address is not None and engine != "ray":
        raise UserError("option '--address': only with --engine ray")
    if engine == "ray":
        from .ray_engine import import_ray

        import_ray()  # without Ray: how to install it, before anything starts
    try:
        with campaign_lock({r.log.parent for r in runs}), \
                click.progressbar(length=len(runs), label=f"campaign {spec.name}", file=sys.stderr) as bar:
            counts = {"done": 0, "failed": 0, "skipped": 0}
            slots = {"n": jobs or os.cpu_count() or 1}  # runs at once: the pool's, or Ray's CPUs

            waiting = {r.run_id: r.options.realtime for r in runs}  # real-time runs go one at a time, last

            def on_outcome(o):
                counts[o.status] += 1
                waiting.pop(o.run_id, None)
                n_rt = sum(waiting.values())
                running = min(slots["n"], len(waiting) - n_rt) or min(1, n_rt)
                bar.label = (f"campaign {spec.name} ({counts['done']} done, {counts['failed']} failed, "
                             f"{running} running)")
                bar.update(1)

            def on_started(seconds, cpus):
                slots["n"] = cpus or slots["n"]
                _echo(f"Ray up in {seconds:.1f} s ({cpus} CPUs)", err=True)

            outcomes = run_campaign(runs, jobs, on_outcome=on_outcome, engine=engine, address=address,
                                    on_started=on_started)
    except CampaignInterrupted as exc:
        _ignore_sigint()
        done = sum(o.status in ("done", "skipped") for o in exc.outcomes)
        _echo(f"\ncampaign {spec.name} interrupted: {done} of {len(runs)} runs complete; "
                   "run the same command again to resume", err=True, lines=True)
        raise click.exceptions.Exit(130) from None
    counts = {k: sum(o.status == k for o in outcomes) for k in ("done", "skipped", "failed")}
    for o in outcomes:
        if o.status == "failed":
            _echo(f"failed: {o.run_id}: {o.detail}", err=True)
    _echo(f"campaign {spec.name}: {counts['done']} run, {counts['skipped']} already complete, "
               f"{counts['failed']} failed; logs in {Path(out) / spec.name}")
    if counts["failed"]:
        raise click.exceptions.Exit(1)


@main.command()
@click.option("--arrangement", "-a", "arrangements", multiple=True, default=("bottle", "arch", "cups"), show_default=True,
              help="Arrangement (repeat for several).")
@click.option("--constraints", "-c", "modes", multiple=True, type=MODE_CHOICE,
              default=("none", "upward", "full", "robust"), show_default=True, help="Constraint mode (repeat for several).")
@click.option("--solver", type=SOLVER_CHOICE, default=None, help="QP solver [default: the config's, auto].")
@click.option("--updates", default=200, show_default=True, type=click.IntRange(10, 100_000), help="Timed updates per case.")
@click.option("--goal", "-g", type=GOAL, default="2,0,-0.25", show_default=True, help="Goal offset the rollout moves toward [m].")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None, help="Controller configuration YAML.")
@ROBOT_OPTION
@click.option("--compare", type=SOLVER_CHOICE, default=None,
              help="Time a second QP solver on the same updates, in the same run, and print the ratio.")
@click.option("--compare-balancing", type=click.Choice(["forces", "cone", "auto"]), default=None,
              help="The second controller's balancing formulation [default: the case's own]; forces: the "
                   "paper's contact-force variables, to time the eliminated forces against them.")
@click.option("--scenario", type=click.Path(dir_okay=False), default=None,
              help="Scenario file: start where it starts and avoid its obstacles and thrown balls (each ball "
                   "known exactly once visible), so sudden events are timed.")
@run_option("task", help="Task file the rollout follows instead of --goal (docs/design.md §Tasks).")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list, one entry per case.")
@translate_errors
def bench(arrangements, modes, solver, updates, goal, config_path, robot, compare, compare_balancing, scenario, task,
          as_json):
    """Time the MPC policy update on a closed-loop rollout of the model (per arrangement x mode).

    Prints median, p95 and max [ms] of the whole update and of each stage (linearise,
    assemble, solve, line search). The machine's load moves absolute numbers: compare rows of one run.
    """
    from .bench import STAGES, bench_case
    from .robot import shared_robot

    if compare_balancing is not None and compare is None:
        raise UserError("--compare-balancing names the formulation of the --compare controller: give --compare too")
    shared_robot(robot)  # a bad robot or scenario file fails before the progress bar
    if scenario is not None:
        from .scenario import load_scenario

        load_scenario(scenario)
    if task is not None:
        from .tasks import load_task

        load_task(task)
    cases = [(a, m) for a in arrangements for m in modes]
    results = []
    with click.progressbar(length=len(cases) * updates, label="benchmarking", file=sys.stderr) as bar:
        for a, m in cases:
            results.append(bench_case(a, m, solver, updates, goal, config_path=config_path, robot=robot,
                                      compare=compare, compare_balancing=compare_balancing, scenario=scenario, task=task,
                                      on_update=lambda: bar.update(1)))
    rows = [r.as_dict() for r in results]
    if as_json:
        click.echo(_dumps(rows))
        return
    table = []
    for r in rows:
        entry = {"arrangement": r["arrangement"], "constraints": r["constraints"], "solver": r["solver"],
                 "balancing": r["balancing"]}
        for stage in STAGES:
            s = r[f"{stage}_ms"]
            entry[f"{stage} med/p95/max [ms]"] = f"{s['median']:.2f} / {s['p95']:.2f} / {s['max']:.2f}"
        entry["fails"] = r["failures"]
        entry["re-solves max/total"] = f"{r['resolves']['max']} / {r['resolves']['total']}"
        entry["fallbacks"] = r["fallbacks"]
        if "compare" in r:
            c = r["compare"]
            entry[f"vs {c['solver']} ({c['balancing']}): total med/p95/max [ms]"] = \
                f"{c['total_ms']['median']:.2f} / {c['total_ms']['p95']:.2f} / {c['total_ms']['max']:.2f}"
            entry["ratio"] = f"{c['ratio']:.2f}"
        table.append(entry)
    _echo(_table(table), lines=True)


# ------------------------------------------------------------------------------------------------
# The real-time runtime (docs/design.md §Runtime)
# ------------------------------------------------------------------------------------------------

ADDRESS_OPTION = click.option("--address", default=None, metavar="HOST:PORT",
                              help="Where the robot server listens and the controller connects "
                                   "[default: 127.0.0.1:5599; another host than loopback needs --keys].")
KEYS_OPTION = click.option("--keys", "keys", type=click.Path(file_okay=False), default=None,
                           help="Folder of CURVE keys made by `upright keys DIR` (authenticated connection).")
LOG_FILE_OPTION = click.option("--log-file", type=click.Path(dir_okay=False), default=None, hidden=True)
#: The robot server's run options (the disturbances of `upright sim` among them).
SERVER_OPTIONS = ("robot", "arrangement", "goal", "duration", "out", "name", "seed", "mu_noise", *NOMINAL, "gui")
CONTROL_OPTIONS = ("robot", "arrangement", "mode", "goal", "task", "solver", "config_path", "control_period", "out",
                   "name")


def _address(address) -> str:
    from .runtime.transport import DEFAULT_ADDRESS

    return address or DEFAULT_ADDRESS


@main.command("robot-server")
@click.option("--driver", default="pybullet", show_default=True, metavar="kinematic|pybullet|mujoco|MODULE:CLASS",
              help="The robot: the PyBullet or MuJoCo stand-in, the exact kinematic one, or your own driver class.")
@ADDRESS_OPTION
@KEYS_OPTION
@named_options(SERVER_OPTIONS)
@click.option("--watchdog", default=0.05, show_default=True, type=click.FloatRange(0.005, 5.0),
              help="Brake every joint to rest when no fresh command came for this long [s].")
@click.option("--state-rate", default=500.0, show_default=True, type=click.FloatRange(10.0, 1000.0),
              help="How often the state is sent to the controller [Hz].")
@click.option("--wait", default=60.0, show_default=True, type=click.FloatRange(0.1, LONGEST_RUN_S),
              help="Longest wait for a controller to take over [s] (exit 2 after it).")
@click.option("--echo-stale", default=0.0, type=click.FloatRange(0.0, 1.0),
              help="Testing: the probability that a state is followed by a duplicate and a 20 ms old one.")
@LOG_FILE_OPTION
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@translate_errors
def robot_server(driver, address, keys, watchdog, state_rate, wait, echo_stale, log_file, as_json, **options):
    """The robot side of the robot interface: state out, velocity commands in, on the wall clock.

    Waits for a controller (`upright control`) to take over, then runs for --duration seconds
    of wall time with a 1 kHz loop: fresh commands are clipped to the robot's limits and held;
    when none came for --watchdog seconds every joint brakes to rest. Logs to an MCAP file
    under --out and exits 0 (130 after Ctrl-C, which brakes the robot first).
    """
    from .runtime.processes import serve
    from .runtime.server import ServerSettings
    from .sim import SimOptions

    settings = ServerSettings(duration=options["duration"], watchdog=watchdog, state_period=1.0 / state_rate, wait=wait)
    _echo(f"robot server ({driver}) on {_address(address)}: waiting for a controller", err=True)
    summary = serve(SimOptions(**options), driver, _address(address), settings, keys, log_file, echo_stale)
    if as_json:
        click.echo(_dumps(summary))
    else:
        _echo(f"log: {summary['log']}")
        _echo(f"ran {summary['duration_s']:.2f} s ({summary['ticks']} ticks, {summary['late_ticks']} late); "
              f"{summary['commands']} commands, {summary['clipped_commands']} clipped; watchdog stops "
              f"{summary['watchdog_stops']}; dropped messages {summary['dropped'] or 'none'}")
        d = summary["driver"]
        if "max_error_m" in d:
            _echo(_table([{"object": n, "max error [mm]": f"{e * 1e3:.2f}",
                           "dropped": "yes" if n in d["dropped"] else "no"} for n, e in d["max_error_m"].items()]),
                  lines=True)
    if summary.get("interrupted"):
        raise click.exceptions.Exit(130)


@main.command()
@ADDRESS_OPTION
@KEYS_OPTION
@named_options(CONTROL_OPTIONS)
@click.option("--command-rate", default=125.0, show_default=True, type=click.FloatRange(10.0, 1000.0),
              help="How often velocity commands are sent [Hz].")
@LOG_FILE_OPTION
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@translate_errors
def control(address, keys, command_rate, log_file, as_json, **options):
    """The MPC as its own process on the wall clock, commanding a robot server.

    Connects to `upright robot-server` at --address, updates its policy every --control-period seconds
    from the newest state and streams velocity commands at --command-rate. A line `dx,dy,dz` on
    stdin (or `upright goal DX,DY,DZ` from anywhere that may reach the server) changes the
    goal while it runs. Exits 0 when the server ends its run, 130 after
    Ctrl-C (the robot braked to rest first), 2 if the server stops answering.
    """
    from .runtime.control import ControlSettings
    from .runtime.processes import control as run_control
    from .sim import SimOptions

    goal = OPTIONS["goal"]

    def goals():  # parsed here, checked against --goal's bounds by the controller (as a GOAL message's)
        for line in sys.stdin:
            text = line.strip()
            if not text:
                continue
            try:
                yield goal.parse(text)
            except (ValueError, TypeError) as exc:
                _echo(f"control: goal {text!r} ignored: {exc}", err=True)

    settings = ControlSettings(period=options["control_period"], command_rate=command_rate)
    summary = run_control(SimOptions(**options), _address(address), settings, keys, log_file,
                          goals())
    if as_json:
        click.echo(_dumps(summary))
    else:
        rt = summary["realtime"]
        _echo(f"log: {summary['log']}")
        _echo(f"{summary['updates']} updates ({summary['failed_updates']} failed, {rt['deadline_misses']} late); state "
              f"age p99 {rt['state_age_ms']['p99']:.2f} ms; command gaps p99 {rt['command_gaps_ms']['p99']:.2f} ms")
    if summary["end"] == "interrupted":
        raise click.exceptions.Exit(130)


def _to_the_server(f):
    """The options of a command that sends the running controller something through the robot
    server: its address, the keys, and how long to wait for its answer."""
    f = click.option("--timeout", default=2.0, show_default=True, type=click.FloatRange(0.1, 60.0),
                     help="How long to wait for the robot server's answer [s].")(f)
    return ADDRESS_OPTION(KEYS_OPTION(f))


@main.command("goal")
@click.argument("offset", metavar="DX,DY,DZ")
@_to_the_server
@translate_errors
def goal(offset, address, keys, timeout):
    """Give the running controller a new goal: the end effector's offset DX,DY,DZ [m, world
    frame] from where it was when the controller took over (as `upright control --goal`).

    Sent to the robot server at --address, which passes it to its active controller. Exits 0
    once the server has passed it on, 2 if no controller is active or no server answers.
    """
    from .runtime.client import send_goal

    option = OPTIONS["goal"]
    try:
        g = option.parse(offset)
    except (ValueError, TypeError) as exc:
        raise click.BadParameter(str(exc), param_hint="'DX,DY,DZ'") from None
    if (problem := option.problem(g)) is not None:
        raise click.BadParameter(problem, param_hint="'DX,DY,DZ'")
    send_goal(_address(address), g, keys, timeout)
    _echo(f"goal offset {option.text(g)} passed to the controller at {_address(address)}")


@main.command("task")
@click.argument("file", type=click.Path(dir_okay=False))
@_to_the_server
@translate_errors
def task(file, address, keys, timeout):
    """Give the running controller a task to follow from where the robot is now (docs/design.md
    §Tasks): a task file (waypoints, a tray path, a joint path with its points) or a joint
    path's CSV.

    Checked here first (a bad file: one line, exit 2), then sent to the robot server at
    --address, which passes it to its active controller. The controller takes a waypoint task
    whatever it was started with; a tray or joint path only if it was started with a task of
    that kind (`upright control --task`: their weights are part of its QP), else it says why
    and carries on. Exits 0 once the server has passed the task on.
    """
    from .runtime.client import send_task
    from .tasks.files import parse_task, read_task_text

    text = read_task_text(file)
    parse_task(text, file)  # a bad task fails here, not in the controller
    send_task(_address(address), text, keys, timeout)
    _echo(f"task {file} passed to the controller at {_address(address)}")


@main.command()
@click.argument("folder", type=click.Path(file_okay=False))
@translate_errors
def keys(folder):
    """Make CURVE keys for a robot server on the network and one controller in FOLDER."""
    from .runtime.keys import make_keys

    for p in make_keys(folder):
        _echo(str(p))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
