"""The ``tde`` command line: one entry point, one subcommand per job.

Errors the user can fix (bad names, out-of-range values, unreadable files) print one line on
stderr and exit with status 2; they never end in a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from tde_control.errors import ConfigError, RunInterrupted, TdeControlError

__all__ = ["main"]


def _parse_override(text: str) -> tuple[str, Any]:
    """``NAME=VALUE`` with VALUE parsed as YAML (``K=[30.0, 30.0, 30.0]``, ``second_tde=false``)."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise ConfigError(f"--set {text!r}: expected NAME=VALUE")
    try:
        return name.strip(), yaml.safe_load(value)
    except yaml.YAMLError as err:
        raise ConfigError(f"--set {text!r}: VALUE is not valid YAML") from err


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    overrides = dict(_parse_override(item) for item in args.set)
    if args.accel_source is not None:
        overrides["accel_source"] = args.accel_source
    if args.fractional_memory is not None:
        overrides["fractional_memory"] = args.fractional_memory
    if args.second_tde is not None:
        overrides["second_tde"] = args.second_tde
    return overrides


def _run_settings(args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """The law to run and the keyword arguments of ``simulate`` for ``tde sim``/``tde demo``:
    a ``--params-file`` (a robot file, a tuning result: its plant and controller sections,
    :mod:`~tde_control.experiments.robot_config`) under the options given on the command
    line. The law is ``--controller``, else the file's ``controller``, else fotsmc_pid; its
    parameters are checked here (for the plant's number of joints)."""
    from tde_control.control.laws import LAWS, law_class
    from tde_control.control.parameters import load_law_params
    from tde_control.experiments.robot_config import read_robot_config

    kwargs: dict[str, Any] = {}
    law = args.controller
    file_params: dict[str, Any] = {}
    controller_section: dict[str, Any] = {}
    if args.params_file is not None:
        try:
            robot = read_robot_config(args.params_file)
        except ConfigError as err:  # its messages begin with the file's name
            raise ConfigError(f"--params-file {err}") from None
        law = law or robot.law
        if law is not None and law not in LAWS:
            raise ConfigError(f"--params-file {args.params_file}: controller {law!r} is not "
                              f"one of {', '.join(LAWS)}")  # fmt: skip
        kwargs = robot.simulate_kwargs()
        file_params = robot.law_params(law or "fotsmc_pid")
        controller_section = robot.controller
    law = law or "fotsmc_pid"
    given = {
        "friction": args.friction, "effort_limits": args.effort_limits,
        **{k: getattr(args, a, None) for k, a in (
            ("payload", "payload"), ("friction_scale", "friction_scale"), ("noise_sd", "noise"),
            ("noise_seed", "noise_seed"), ("command_latency_steps", "latency"), ("q0", "q0"),
        )},
    }  # fmt: skip
    kwargs.update({k: v for k, v in given.items() if v is not None})
    if args.sensor is not None:  # the profile replaced; the file's own sensor keys still apply
        from sim_plant.sensor import SENSOR_KEYS, sensor_settings

        plant = robot.plant if args.params_file is not None else {}
        kwargs["sensor"] = sensor_settings(args.sensor, {k: plant.get(k) for k in SENSOR_KEYS})
    kwargs.setdefault("friction", "stribeck")
    kwargs["overrides"] = {**file_params, **(_overrides(args) if hasattr(args, "set") else {})}
    n = kwargs["model"].n_joints if "model" in kwargs else 3
    try:
        load_law_params(law, law_class(law).SPECS, kwargs["overrides"],
                        getattr(args, "config", None), n)  # fmt: skip
    except ConfigError as err:
        where = f"--params-file {args.params_file}: " if args.params_file is not None else ""
        raise ConfigError(f"{where}{err}") from None
    if getattr(args, "trajectory_file", None):
        kwargs["commanded"] = [
            _trajectory_file(path, kwargs, controller_section) for path in args.trajectory_file
        ]
        kwargs.setdefault("trajectory", "hold")  # until it starts, as the controller node
    return law, kwargs


def _trajectory_file(path: Path, kwargs: dict[str, Any], controller: dict[str, Any]) -> Any:
    """``--trajectory-file``, validated for the run's joints and the file's controller
    settings (``allow_partial_joints_goal``, ``position_limits``) as the controller node does."""
    from sim_plant.plants import PUMA_JOINTS
    from tde_control.control.joint_trajectory import read_trajectory_file

    joints = list(kwargs["model"].joint_names) if "model" in kwargs else list(PUMA_JOINTS)
    limits = controller.get("position_limits")
    if limits is not None:
        if len(limits) != 2 * len(joints):
            raise ConfigError(f"position_limits: expected {2 * len(joints)} values (lower and "
                              "upper per joint)")  # fmt: skip
        limits = [limits[i : i + 2] for i in range(0, len(limits), 2)]
    return read_trajectory_file(
        path, joints, allow_partial=bool(controller.get("allow_partial_joints_goal", False)),
        position_limits=limits,
    )  # fmt: skip


def _cmd_sim(args: argparse.Namespace) -> int:
    """One in-process closed-loop run; prints the RMS summary, optionally writes JSON."""
    from tde_control.analysis.metrics import chattering_warnings
    from tde_control.experiments.sim import json_safe, simulate, tracking_metrics

    args.controller, kwargs = _run_settings(args)
    result = simulate(args.controller, duration=args.duration, config=args.config, **kwargs)
    for warning in result.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    metrics = tracking_metrics(result)
    joints = result.settings.get("joints") or [f"joint{j + 1}" for j in range(len(metrics["rms"]))]
    second = result.settings.get("law_params", {}).get("second_tde")
    for warning in chattering_warnings(joints, metrics["chattering_after_1s"],
                                       result.settings.get("effort_limits"), second,
                                       sensed="sensor" in result.settings):  # fmt: skip
        print(f"warning: {warning}", file=sys.stderr)
    report = {**metrics, "message": result.message, "settings": result.settings}
    width = max(10, *(len(j) for j in joints))
    rows = [
        ("", joints, "s"),
        ("RMS error (rad)", metrics["rms"], ".3e"),
        ("RMS second half (rad)", metrics["rms_second_half"], ".3e"),
        ("peak |torque| (N m)", metrics["peak_torque"], ".1f"),
        ("chattering after 1 s (N m/sample)", metrics["chattering_after_1s"], ".3g"),
    ]
    label = max(len(r[0]) for r in rows)
    print(f"{args.controller}, friction={kwargs['friction']}, {args.duration:g} s: "
          f"{result.message}")  # fmt: skip
    for name, values, spec in rows:
        print(f"  {name:<{label}}  " + "  ".join(f"{format(v, spec):>{width}}" for v in values))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(json_safe(report), indent=2, allow_nan=False) + "\n")
        print(f"wrote {args.json}")
    return 0 if result.success else 1


def _cmd_send_trajectory(args: argparse.Namespace) -> int:
    """``tde send-trajectory FILE``: publish it to a running controller and follow it."""
    printer = lambda line: print(line, flush=True)  # noqa: E731
    tolerances = {"path_tolerance": args.path_tolerance, "goal_tolerance": args.goal_tolerance,
                  "goal_time_tolerance": args.goal_time_tolerance}  # fmt: skip
    if args.action:
        from tde_control.nodes.send_goal import send_goal

        result = send_goal(args.file, args.namespace or "", wait_s=args.wait,
                           timeout_s=args.timeout, printer=printer, **tolerances)  # fmt: skip
    else:
        given = [k for k, v in tolerances.items() if v is not None]
        if given:
            raise ConfigError(
                f"--{given[0].replace('_', '-')} is a goal's: it needs --action (the topic's "
                "tolerances are the controller's constraints parameters)"
            )
        from tde_control.nodes.send_trajectory import send_trajectory

        result = send_trajectory(args.file, args.namespace or "", wait_s=args.wait,
                                 timeout_s=args.timeout, printer=printer)  # fmt: skip
    print(f"{result.outcome}{': ' + result.detail if result.detail else ''}", flush=True)
    return result.exit_status


def _cmd_robot_check(args: argparse.Namespace) -> int:
    """``tde robot check FILE``: the report of :func:`check_robot`; exit 1 with errors (not
    for warnings alone)."""
    from tde_control.experiments.robot_check import check_robot, format_robot_check

    report = check_robot(args.file, samples=args.samples, seed=args.seed)
    print(json.dumps(report.to_dict(), indent=2) if args.json else format_robot_check(report))
    return 1 if report.errors else 0


def _cmd_robot_init(args: argparse.Namespace) -> int:
    """``tde robot init MODEL --out NAME.yaml``: the files of :func:`write_robot_init`."""
    from tde_control.experiments.robot_init import write_robot_init

    r, robot, tunes = write_robot_init(args.model, args.out, args.joints, args.force)
    print(f"{len(r.joints)} joints: {', '.join(r.joints)}"
          + (f" (left out: {', '.join(r.left_out)})" if r.left_out else ""))  # fmt: skip
    for name, limit, source in zip(r.joints, r.effort_limits or [None] * len(r.joints),
                                   r.limit_sources, strict=True):  # fmt: skip
        print(f"  {name}: drive limit {'none' if limit is None else f'{limit:.3g} N m'} "
              f"({source})")  # fmt: skip
    print(f"initial position: {r.initial_source}")
    print(f"alpha (plain TDE): [{', '.join(f'{a:.3g}' for a in r.alpha)}], whole-arm margin "
          f"{r.margin:.3g}")  # fmt: skip
    for note in r.notes:
        print(f"note: {note}")
    print(f"PD (no gravity compensation): Kp [{', '.join(f'{k:.3g}' for k in r.pd_gains[0])}]"
          f", Kd [{', '.join(f'{k:.3g}' for k in r.pd_gains[1])}]")  # fmt: skip
    print(f"wrote {robot} and the tuning specs {', '.join(str(p) for p in tunes.values())}")
    tune = tunes["fotsmc_pid"]
    print(
        f"next: tde robot check {robot}; tde sim --params-file {robot}; "
        f"tde tune {tune} --out runs/tune_{robot.stem}_fotsmc_pid"
    )
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    """The runs of a spec into a directory (results.csv, summary.md, figures/)."""
    from tde_control.experiments.sweep import DEFAULT_BATCH_SIZE, SweepInterruptedError, run_sweep

    try:
        batch_size = DEFAULT_BATCH_SIZE if args.batch_size is None else args.batch_size
        result = run_sweep(
            args.spec, args.out, scheduler=args.scheduler, workers=args.workers,
            batch_size=batch_size, resume=args.resume, progress=not args.no_progress,
        )  # fmt: skip
    except SweepInterruptedError as err:
        print(f"tde sweep: {err}", file=sys.stderr)
        return 130
    diverged = sum(r["diverged"] == "true" for r in result.rows)
    print(
        f"{len(result.rows)} runs ({result.batches_run} batches run, {result.batches_resumed} "
        f"kept), {diverged} diverged: {result.out / 'results.csv'}, {result.out / 'summary.md'}"
    )
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    """Tune a law's parameters (a spec) into a directory (tuned.yaml, best.json, report.md)."""
    from tde_control.experiments.tune import TuningInterruptedError, run_tuning

    try:
        result = run_tuning(
            args.spec, args.out, scheduler=args.scheduler, workers=args.workers,
            resume=args.resume, progress=not args.no_progress,
        )  # fmt: skip
    except TuningInterruptedError as err:
        print(f"tde tune: {err}", file=sys.stderr)
        return 130
    best = result.best
    state = "feasible" if best.feasible else f"INFEASIBLE (violation {best.violation:.4g})"
    print(
        f"{result.trials} trials ({result.trials_run} evaluated now): best trial "
        f"{result.best_number}, cost {best.cost:.6g} rad, {state}; start {result.start.cost:.6g}"
        f" rad\n  {result.out / 'tuned.yaml'}, {result.out / 'best.json'}, "
        f"{result.out / 'report.md'}"
    )
    if not best.feasible:
        print(f"tde tune: every trial is infeasible (the best violates "
              f"{', '.join(k for k, v in best.violations.items() if v > 0)}): nothing to use; "
              "see report.md", file=sys.stderr)  # fmt: skip
        return 1
    if result.best_number == result.start_number or best.value >= result.start.value:
        print("tde tune: no trial beat the starting point: tuned.yaml holds the start's gains",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _fmt(values: Sequence[float], spec: str = ".3e") -> str:
    return "  ".join(format(v, spec) for v in values)


def _cmd_paper(args: argparse.Namespace) -> int:
    """The paper's comparison: Tables 2-3, Figures 2-7, the recommended configuration."""
    from tde_control.experiments.paper import run_paper

    run_paper(
        args.out, args.duration, progress=lambda line: print(line, flush=True),
        fractional_memory=args.fractional_memory,
    )  # fmt: skip
    return 0


def _files_per_node(path: Path | None, namespace: str | None) -> dict[str, list[Path]]:
    """The ``--params-file`` of ``tde demo`` for each node it has a section for (rcl's
    matching in ``namespace``); ConfigError when it has one for neither (rclpy would ignore
    the file and the default arm would run)."""
    from tde_control.control.parameters import applying_sections, no_section_message

    if path is None:
        return {"plant": [], "controller": []}
    doc = yaml.safe_load(Path(path).read_text())  # (read and checked by _run_settings)
    ns = "/" + namespace.strip("/") if namespace and namespace.strip("/") else ""
    names = {node: f"{ns}/{node}" for node in ("plant", "controller")}
    files = {node: [path] if applying_sections(doc, name) else [] for node, name in names.items()}
    if not any(files.values()):
        raise ConfigError(no_section_message(path, doc, list(names.values())))
    return files


def _cmd_demo(args: argparse.Namespace) -> int:
    """The main job: plant, controller and recorder as three processes, a bag, its analysis."""
    from tde_control.analysis import analyze_bags, default_output_dir
    from tde_control.experiments.robot_config import read_robot_config
    from tde_control.nodes.demo import run_loop

    args.controller, kwargs = _run_settings(args)  # checks the file before anything starts
    plant_params = []
    if args.effort_limits is not None:
        plant_params.append(f"effort_limits:={[float(x) for x in args.effort_limits]}")
    if args.sensor is not None:
        plant_params.append(f"sensor:={args.sensor}")
    files = _files_per_node(args.params_file, args.namespace)
    controller_params = []
    if args.trajectory_file:  # (checked by _run_settings above)
        if len(args.trajectory_file) > 1:
            raise ConfigError("--trajectory-file: tde demo follows one file (tde sim several)")
        controller_params.append(f"trajectory_file:={args.trajectory_file[0].resolve()}")
        if args.params_file is None or read_robot_config(args.params_file).trajectory[0] is None:
            controller_params.append("trajectory:=hold")  # as _run_settings in process
    print(
        f"running plant, controller ({args.controller}) and recorder for {args.duration:g} s "
        f"simulated, lock-step, friction={kwargs['friction']} ...",
        flush=True,
    )
    run = run_loop(
        args.controller, kwargs["friction"], args.duration, args.output,
        plant_params=plant_params, controller_params=controller_params,
        controller_params_files=files["controller"], plant_params_files=files["plant"],
        namespace=args.namespace,
    )  # fmt: skip
    if run.interrupted:
        kept = (
            f"the bag {run.bag} is closed (tde analyze {run.bag})"
            if run.bag is not None and (run.bag / "metadata.yaml").is_file()
            else "nothing was recorded"
        )
        raise RunInterrupted(run.simulated_s, args.duration, kept)
    failed = {n: rc for n, rc in run.returncodes.items() if rc != 0}
    if failed:
        for name in failed:
            tail = run.logs.get(name, "").strip().splitlines()[-5:]
            print(f"{name} exited with {failed[name]}:\n  " + "\n  ".join(tail), file=sys.stderr)
        return 1
    assert run.bag is not None
    out = default_output_dir(run.bag)
    try:
        result = analyze_bags([run.bag], out=out, namespace=args.namespace)
    except KeyboardInterrupt:
        raise RunInterrupted(
            run.simulated_s, args.duration,
            f"while writing the analysis; the bag {run.bag} is complete (tde analyze {run.bag})",
        ) from None  # fmt: skip
    print(f"bag: {run.bag} ({run.wall_s:.1f} s wall)")
    print(f"analysis (metrics.json, metrics.csv, table.md, figures): {out}")
    print(result.table)
    _warn_of_chattering(result)
    limits = kwargs.get("effort_limits")
    print(
        "Peak |torque| is the largest command of the run, the start-up transient included: "
        + (f"the plant clipped what it applied to the drive limits {limits} N m."
           if limits else "this plant applies no drive limits (--effort-limits N_M ...; the "
           "PUMA 560's drives give 97.6, 186.4, 89.4 N m, AKB 1986), so a peak far above them "
           "is a torque no real drive delivers. The paper's headline compares RMS for t >= 2 s.")
    )  # fmt: skip
    return 0


def _cmd_bag_info(args: argparse.Namespace) -> int:
    """``ros2 bag info`` without ROS: duration, counts, per-topic type, format and QoS."""
    from tde_control.bags import bag_info, format_bag_info

    info = bag_info(args.bag, allow_truncated=args.allow_truncated)
    if args.json:
        print(json.dumps(info.to_dict(), indent=2))
    else:
        print(format_bag_info(info))
    return 0


def _cmd_bag_reindex(args: argparse.Namespace) -> int:
    """Rebuild a bag of a killed recorder: finished MCAP file and metadata.yaml, original kept."""
    from tde_control.bags.reindex import reindex_bag

    result = reindex_bag(args.bag)
    counts = ", ".join(f"{t}: {n}" for t, n in result.message_counts.items())
    print(f"reindexed {result.path}: {result.message_count} messages ({counts})")
    print(f"new file: {result.mcap.name}; original kept as {result.original.name}")
    return 0


def _window(values: Sequence[float] | None) -> tuple[float, float] | None:
    if values is None:
        return None
    start, end = (float(v) for v in values)
    if not start < end:
        raise ConfigError(f"--window {start:g} {end:g}: need START < END (s)")
    return start, end


def _cmd_analyze(args: argparse.Namespace) -> int:
    """Metrics, comparison table and paper-style figures of recorded bags."""
    from tde_control.analysis import analyze_bags, default_output_dir

    out = args.out if args.out is not None else default_output_dir(args.bags[0])
    result = analyze_bags(
        args.bags,
        out=out,
        figures=not args.no_figures,
        states_topic=args.states_topic,
        reference_topic=args.reference_topic,
        namespace=args.namespace,
        joints=args.joints,
        window=_window(args.window),
        band=args.band,
        chatter_from=args.chatter_from,
        torque=args.torque,
        include_last=args.include_last,
        allow_truncated=args.allow_truncated,
    )
    print(result.table)
    _warn_of_chattering(result)
    print(f"wrote {', '.join(p.name for p in result.files)} into {out}")
    return 0


def _warn_of_chattering(result: Any) -> None:
    """``tde analyze``/``tde demo``: one warning per joint of a run whose command chatters (a
    bag does not record drive limits: 1 N m per sample)."""
    from tde_control.analysis.metrics import chattering_warnings

    since = result.settings.get("chatter_from", 1.0)
    for m in result.metrics:
        for line in chattering_warnings(list(m.joints), m.column("chattering_index"),
                                        since=since):  # fmt: skip
            print(f"warning: {m.label}: {line}", file=sys.stderr)


def _cmd_replay(args: argparse.Namespace) -> int:
    """Re-run a law offline on the recorded states; compare with the recorded commands."""
    from tde_control.analysis.replay import format_replay, replay

    result = replay(
        args.bag,
        args.controller,
        overrides=dict(_parse_override(item) for item in args.set),
        config=args.config,
        trajectory=args.trajectory,
        period=args.period,
        joints=args.joints,
        states_topic=args.states_topic,
        reference_topic=args.reference_topic,
        namespace=args.namespace,
        tolerance=args.tolerance,
        allow_truncated=args.allow_truncated,
    )
    print(format_replay(result))
    if args.json is not None:
        try:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(result.to_dict(), indent=2) + "\n")
        except OSError as err:
            raise ConfigError(f"--json {args.json}: cannot write ({err.strerror})") from err
        print(f"wrote {args.json}")
    return 1 if args.check and not result.agree else 0


def _add_topic_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--namespace", default=None, metavar="NS",
        help="the loop's namespace in the bag (/left); default: the root loop's, else the "
        "bag's only one",
    )  # fmt: skip
    p.add_argument(
        "--states-topic",
        default=None,
        help="JointState of the robot (default: <namespace>/joint_states)",
    )
    p.add_argument(
        "--reference-topic", default=None,
        help="JointState: desired position/velocity, effort = commanded torque (default: "
        "<namespace>/controller/reference)",
    )  # fmt: skip
    p.add_argument("--joints", nargs="+", default=None, metavar="NAME",
                   help="joint names to use, in order (default: from the messages)")  # fmt: skip
    p.add_argument("--allow-truncated", action="store_true",
                   help="read the complete part of an MCAP file that was never closed")  # fmt: skip


def _add_analysis_parsers(sub: Any, laws: Sequence[str]) -> None:
    from tde_control.analysis import DEFAULT_BAND
    from tde_control.analysis.replay import DEFAULT_TOLERANCE
    from tde_control.control.trajectory import TRAJECTORIES

    bag = sub.add_parser("bag", help="inspect rosbag2 bags (no ROS needed)")
    bag_sub = bag.add_subparsers(dest="bag_command", required=True)
    info = bag_sub.add_parser("info", help="what ros2 bag info prints, plus QoS per topic")
    info.add_argument("bag", type=Path, help="bag directory or .mcap file")
    info.add_argument("--json", action="store_true", help="print JSON instead of text")
    info.add_argument(
        "--allow-truncated",
        action="store_true",
        help="count the complete chunks of a truncated file",
    )
    info.set_defaults(func=_cmd_bag_info, command="bag info")
    reindex = bag_sub.add_parser(
        "reindex",
        help="rebuild a bag of a killed recorder (summary, metadata.yaml); keeps <file>.orig",
    )
    reindex.add_argument("bag", type=Path, help="bag directory (or its .mcap file)")
    reindex.set_defaults(func=_cmd_bag_reindex, command="bag reindex")

    an = sub.add_parser(
        "analyze", help="metrics, comparison table and figures of recorded bags (no ROS needed)"
    )
    an.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="bag directories or .mcap")
    an.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default: <bag>_analysis/ beside the first bag, as tde demo)",
    )
    _add_topic_options(an)
    an.add_argument(
        "--window",
        type=float,
        nargs=2,
        default=None,
        metavar=("START", "END"),
        help="extra RMS window START <= t < END (s)",
    )
    an.add_argument(
        "--band",
        type=float,
        default=DEFAULT_BAND,
        help=f"settling band (rad, default {DEFAULT_BAND:g})",
    )
    an.add_argument(
        "--chatter-from",
        type=float,
        default=1.0,
        help="start (s) of the chattering index span (default 1)",
    )
    an.add_argument(
        "--torque",
        choices=("auto", "commanded", "measured"),
        default="auto",
        help="commanded = reference effort; measured = state effort",
    )
    an.add_argument(
        "--include-last",
        action="store_true",
        help="keep the final state (it only closes the last period)",
    )
    an.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    an.set_defaults(func=_cmd_analyze)  # fmt: skip

    rp = sub.add_parser(
        "replay", help="re-run a law offline on a bag's states; compare with the recorded torques"
    )
    rp.add_argument("bag", type=Path, help="bag directory or .mcap file")
    rp.add_argument(
        "--controller",
        choices=laws,
        default=None,
        help="law to replay (default: the one recorded in the bag)",
    )
    rp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter of the replayed law (default: the recorded ones)",
    )
    rp.add_argument("--config", type=Path, default=None, help="parameter file (YAML)")
    rp.add_argument("--trajectory", choices=list(TRAJECTORIES), default="paper")
    rp.add_argument("--period", type=float, default=1e-3, help="control period h (s)")
    _add_topic_options(rp)
    rp.add_argument(
        "--tolerance",
        type=float,
        default=DEFAULT_TOLERANCE,
        help=f"N m for 'agree' (default {DEFAULT_TOLERANCE:g})",
    )
    rp.add_argument(
        "--check", action="store_true", help="exit with status 1 when the torques do not agree"
    )
    rp.add_argument("--json", type=Path, default=None, help="write the summary here")
    rp.set_defaults(func=_cmd_replay)  # fmt: skip


def _add_run_options(p: argparse.ArgumentParser, laws: Sequence[str]) -> None:
    p.add_argument("--controller", choices=laws, default=None,
                   help="the law (default: the --params-file's, else fotsmc_pid)")  # fmt: skip
    p.add_argument(
        "--friction",
        choices=("none", "stribeck"),
        default=None,
        help="the plant's friction (default: the --params-file's, else stribeck)",
    )
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds")
    p.add_argument(
        "--params-file", type=Path, default=None, metavar="YAML",
        help="a ROS 2 parameter file: a robot (config/robots/: its plant and controller "
        "sections) or a controller's (config/tuned/fotsmc_pid.yaml: its law parameters over "
        "config/controllers.yaml); the options given here take precedence",
    )  # fmt: skip
    p.add_argument("--effort-limits", type=float, nargs="+", default=None, metavar="N_M",
                   help="drive limits of the plant, one per joint (default: none)")  # fmt: skip
    p.add_argument(
        "--sensor", default=None, metavar="PROFILE",
        help="what the controller measures: a profile of config/sensors.yaml (ideal, "
        "encoder_1e-4, ...; docs/sensing.md); default: the --params-file's, else ideal",
    )  # fmt: skip
    p.add_argument(
        "--trajectory-file", type=Path, nargs="+", default=None, metavar="YAML",
        help="trajectory files (docs/trajectories.md), each followed from its start_time (the "
        "first by default from the start), the initial position held until then unless the "
        "--params-file sets a trajectory; tde demo takes one",
    )  # fmt: skip


def _add_cluster_job_options(p: argparse.ArgumentParser, job: str, specs: str) -> None:
    """The options of a spec run on a Dask cluster into a results directory (sweep, tune)."""
    p.add_argument("spec", type=Path, help=f"{job} spec (YAML; {specs})")
    p.add_argument("--out", type=Path, required=True, help="results directory (new)")
    p.add_argument(
        "--scheduler", default=None, metavar="tcp://HOST:PORT",
        help="an existing Dask scheduler; default: a LocalCluster on this machine",
    )  # fmt: skip
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: one per core)")  # fmt: skip
    p.add_argument("--resume", action="store_true", help=f"continue an interrupted {job}")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _parser() -> argparse.ArgumentParser:
    from tde_control.control.differentiator import ACCEL_SOURCES
    from tde_control.control.fractional import FRACTIONAL_MEMORIES
    from tde_control.control.laws import LAWS

    parser = argparse.ArgumentParser(prog="tde", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="run plant, controller and recorder; summarise the bag")
    _add_run_options(demo, list(LAWS))
    demo.add_argument("--output", type=Path, default=None, help="bag directory (new)")
    demo.add_argument(
        "--namespace",
        default=None,
        metavar="NS",
        help="run the loop in this ROS namespace (/left): its topics move with it",
    )
    demo.set_defaults(func=_cmd_demo)

    sim = sub.add_parser("sim", help="one in-process closed-loop run")
    _add_run_options(sim, list(LAWS))
    sim.add_argument("--accel-source", choices=list(ACCEL_SOURCES), default=None)
    sim.add_argument(
        "--fractional-memory", choices=list(FRACTIONAL_MEMORIES), default=None,
        help="Grünwald-Letnikov memory: full (exact reference) or bounded (constant cost); "
        "default: from the config (bounded)",
    )  # fmt: skip
    sim.add_argument(
        "--second-tde", action=argparse.BooleanOptionalAction, default=None,
        help="extrapolating TDE of eq. 31 (default: from the config)",
    )  # fmt: skip
    sim.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE",
        help="override a law parameter, e.g. --set integral_init=surface --set K1=50.0",
    )  # fmt: skip
    sim.add_argument(
        "--payload", type=float, default=None, metavar="KG",
        help="point mass at the wrist centre, unknown to the law (rated: 2.5 kg)",
    )  # fmt: skip
    sim.add_argument(
        "--friction-scale", type=float, default=None, metavar="S",
        help="stribeck: multiply the friction levels b0, b1, b2 by S",
    )  # fmt: skip
    sim.add_argument(
        "--noise", type=float, nargs=2, default=None, metavar=("SD_Q", "SD_QD"),
        help="measurement noise seen by the law: standard deviations on q (rad), q' (rad/s)",
    )  # fmt: skip
    sim.add_argument("--noise-seed", type=int, default=None, help="seed of the noise")
    sim.add_argument(
        "--latency", type=int, default=None, metavar="STEPS",
        help="apply each command this many steps late (as the plant's command_latency_steps)",
    )  # fmt: skip
    sim.add_argument("--q0", type=float, nargs="+", default=None, metavar="RAD",
                     help="initial position, one per joint (default: the plant's; the PUMA: "
                     "the paper's)")  # fmt: skip
    sim.add_argument("--config", type=Path, default=None, help="parameter file (YAML)")
    sim.add_argument("--json", type=Path, default=None, help="write the metrics here")
    sim.set_defaults(func=_cmd_sim)

    paper = sub.add_parser("paper", help="reproduce Tables 2-3 and Figures 2-7")
    paper.add_argument("--out", type=Path, default=Path("docs"), help="output directory")
    paper.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    paper.add_argument(
        "--fractional-memory", choices=list(FRACTIONAL_MEMORIES), default="full",
        help="full (default: the exact reference) or bounded",
    )  # fmt: skip
    paper.set_defaults(func=_cmd_paper)

    sweep = sub.add_parser("sweep", help="many in-process runs of a spec, on a Dask cluster")
    _add_cluster_job_options(sweep, "sweep", "config/sweeps/")
    sweep.add_argument("--batch-size", type=int, default=None, help="runs per Dask task")
    sweep.set_defaults(func=_cmd_sweep)

    tune = sub.add_parser("tune", help="tune a law's parameters with Optuna (a spec)")
    _add_cluster_job_options(tune, "tuning", "config/tuning/")
    tune.set_defaults(func=_cmd_tune)

    send = sub.add_parser(
        "send-trajectory",
        help="send a trajectory file to a running controller and follow it to its end",
    )
    send.add_argument("file", type=Path, help="trajectory file (YAML, docs/trajectories.md)")
    send.add_argument("--namespace", default=None, metavar="NS", help="the loop's namespace")
    send.add_argument("--wait", type=float, default=10.0,
                      help="seconds to wait for the controller's subscription")  # fmt: skip
    send.add_argument("--timeout", type=float, default=None,
                      help="seconds to wait for the end (default: its duration + 30)")  # fmt: skip
    send.add_argument("--action", action="store_true",
                      help="send it as a FollowJointTrajectory goal (cancelled on Ctrl-C), not "
                           "on the topic")  # fmt: skip
    for name, what in (("path", "path tolerance (rad) of every joint"),
                       ("goal", "goal tolerance (rad) of every joint")):  # fmt: skip
        send.add_argument(f"--{name}-tolerance", type=float, default=None, metavar="RAD",
                          help=f"with --action: the goal's {what}; < 0 turns the controller's "
                               "off; default: the controller's")  # fmt: skip
    send.add_argument("--goal-time-tolerance", type=float, default=None, metavar="S",
                      help="with --action: seconds after the last point to be within the "
                           "goal tolerance; default: the controller's constraints.goal_time",
                      )  # fmt: skip
    send.set_defaults(func=_cmd_send_trajectory)

    robot = sub.add_parser("robot", help="robots: what an arm asks of the TDE gain alpha")
    robot_sub = robot.add_subparsers(dest="robot_command", required=True)
    check = robot_sub.add_parser(
        "check", help="inertia, alpha ranges, gravity vs drive limits of a model or robot file"
    )
    check.add_argument(
        "file", help="a model file (.xml, .urdf), a robot parameter file (.yaml) or puma560"
    )
    check.add_argument("--samples", type=int, default=500, help="random configurations")
    check.add_argument("--seed", type=int, default=0, help="seed of the configurations")
    check.add_argument("--json", action="store_true", help="print JSON instead of text")
    check.set_defaults(func=_cmd_robot_check, command="robot check")
    init = robot_sub.add_parser(
        "init", help="a robot parameter file and its tuning spec from an MJCF or URDF model"
    )
    init.add_argument("model", help="the arm's model file (.xml MJCF, .urdf)")
    init.add_argument("--joints", nargs="+", default=None, metavar="J",
                      help="the joints to control, in order (default: every hinge and "
                           "slide)")  # fmt: skip
    init.add_argument("--out", type=Path, required=True, metavar="NAME.yaml",
                      help="the robot file to write (and NAME_tune.yaml beside it)")  # fmt: skip
    init.add_argument("--force", action="store_true", help="overwrite existing files")
    init.set_defaults(func=_cmd_robot_init, command="robot init")

    _add_analysis_parsers(sub, list(LAWS))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``tde`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except TdeControlError as err:
        print(f"tde {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # RunInterrupted says how far the run got
        print(f"tde {args.command}: {str(err) or 'interrupted'}", file=sys.stderr, flush=True)
        return 130


if __name__ == "__main__":
    sys.exit(main())
