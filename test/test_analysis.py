"""Tests of tde_control.analysis and ``tde analyze`` (issue 5).

Oracles: closed forms of the metrics on synthetic signals (sums of sin^2 over whole periods,
alternating torques), ``tde_control.experiments.sim.rms_windows``/``tracking_metrics`` (the numbers
of the paper tables computed in-process), and — in the ROS test — a run recorded by the real nodes
against ``simulate()`` of the same run.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tde_control.analysis import (
    METRICS,
    OutputError,
    analyze_bags,
    analyze_run,
    compute_metrics,
    default_output_dir,
    format_table,
    load_run,
)
from tde_control.bags import BagReadError, BagWriter, QosProfile, TopicNotFoundError, write_loop_bag
from tde_control.cli import main
from tde_control.control.trajectory import PaperTrajectory
from tde_control.errors import ConfigError
from tde_control.experiments.sim import rms_windows, simulate, tracking_metrics

JOINTS = ("joint1", "joint2", "joint3")
H_NS = 1_000_000
A = np.array([0.001, 0.002, 0.004])  # sinusoidal error amplitude after 1 s (rad)
E0 = 0.05  # error during the first second (rad)
C = np.array([20.0, -40.0, 5.0])  # torque mean (N m)
D = np.array([0.25, 0.75, 0.1])  # torque alternation (N m): increments of 2 D per sample


def known_run(n_states: int, seed: int = 0) -> dict[str, np.ndarray]:
    """States 0..n_states-1 at 1 kHz with a known error and torque (see the constants).

    e = E0 for t < 1 s, then A sin(2 pi t); tau_k = C + D (-1)^k; reference = paper trajectory.
    """
    k = np.arange(n_states)
    t = k * H_NS / 1e9
    traj = PaperTrajectory()
    ref = np.array([traj.evaluate(x).q for x in t])
    ref_qd = np.array([traj.evaluate(x).qd for x in t])
    e = np.where((t < 1.0)[:, None], E0, A * np.sin(2 * np.pi * t)[:, None])
    tau = C + D * np.where(k % 2 == 0, 1.0, -1.0)[:, None]
    effort = np.vstack((np.zeros((1, 3)), tau[:-1]))  # applied over the previous period
    return {"stamp": k * H_NS, "t": t, "q": ref + e, "qd": ref_qd, "effort": effort,
            "ref_q": ref, "ref_qd": ref_qd, "tau": tau, "e": e}  # fmt: skip


def write_known(path: Path, n_states: int, controller: str = "fotsmc_pid", **kw) -> Path:
    r = known_run(n_states)
    return write_loop_bag(
        path, r["stamp"], JOINTS, r["q"], r["qd"], r["effort"], r["ref_q"], r["ref_qd"],
        r["tau"], custom_data={"controller": controller}, t0_ns=1_700_000_000_000_000_000, **kw,
    )  # fmt: skip


@pytest.fixture(scope="module")
def bag60(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """60 s at 1 kHz: 60,001 states + references + commands = 180,003 messages."""
    return write_known(tmp_path_factory.mktemp("b60") / "run60", 60_001)


@pytest.fixture(scope="module")
def bag3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_known(tmp_path_factory.mktemp("b3") / "run3", 3_001)


# --------------------------------------------------------------------------------------------
# compute_metrics on synthetic data with known answers


def test_metrics_closed_forms() -> None:
    r = known_run(60_000)  # 60 s of samples, t = 0 .. 59.999
    m = compute_metrics(r["t"], r["e"], r["tau"], 60.0, window=(10.0, 20.0))
    # sum over k of sin^2(2 pi k / 1000) over 59 whole periods = 59 * 500 exactly.
    np.testing.assert_allclose(m["rms"], np.sqrt((1000 * E0**2 + 29_500 * A**2) / 60_000))
    for key in ("rms_second_half", "rms_after_1s", "rms_after_2s", "rms_window"):
        np.testing.assert_allclose(m[key], A / math.sqrt(2), rtol=1e-12)
    np.testing.assert_allclose(m["max_abs_error"], E0)
    np.testing.assert_allclose(m["settling_time"], 1.0)
    np.testing.assert_allclose(m["rms_torque"], np.sqrt(C**2 + D**2), rtol=1e-12)
    np.testing.assert_allclose(m["peak_torque"], np.abs(C) + D)
    np.testing.assert_allclose(m["chattering_index"], 2 * D, rtol=1e-12)
    # Reversals need both increments above 1 N m: only joint 2 (2 D = 1.5 N m); 59 000
    # increments with t_k >= 1 s give 58 999 consecutive pairs.
    np.testing.assert_array_equal(m["torque_reversals"], [0, 58_999, 0])
    assert set(m) == set(METRICS)


def test_settling_never_reached_and_empty_windows_are_nan() -> None:
    t = np.arange(100) * 1e-3
    e = np.column_stack((np.full(100, 0.5), np.zeros(100), np.r_[np.zeros(99), 1.0]))
    tau = np.column_stack((np.ones(100), np.full(100, np.nan), np.ones(100)))
    m = compute_metrics(t, e, tau, window=(5.0, 6.0), band=0.1)
    assert np.isnan(m["settling_time"][0])  # always outside
    assert m["settling_time"][1] == 0.0  # always inside
    assert np.isnan(m["settling_time"][2])  # leaves the band at the last sample
    assert np.isnan(m["rms_window"]).all()
    assert np.isnan(m["rms_after_1s"]).all()
    assert np.isnan(m["rms_torque"][1]) and np.isnan(m["peak_torque"][1])
    assert m["rms_torque"][0] == 1.0
    assert np.isnan(m["chattering_index"]).all()  # no sample after chatter_from = 1 s


def test_nan_torque_samples_are_ignored() -> None:
    t = np.arange(5) * 0.5
    tau = np.array([[1.0], [np.nan], [3.0], [-3.0], [3.0]])
    m = compute_metrics(t, np.zeros((5, 1)), tau, chatter_from=0.0)
    assert m["peak_torque"][0] == 3.0
    assert m["rms_torque"][0] == pytest.approx(math.sqrt((1 + 9 + 9 + 9) / 4))
    assert m["chattering_index"][0] == pytest.approx(6.0)  # |-6| and |6|; NaN increments out
    assert m["torque_reversals"][0] == 1


def test_metrics_equal_the_in_process_tables() -> None:
    """The same windows as tde sim / tde paper (tde_control.experiments.sim.rms_windows)."""
    sim = simulate("fotsmc_pid", "stribeck", 2.5)
    ours = compute_metrics(sim.t, sim.error, sim.tau_cmd, 2.5)
    ref = rms_windows(sim.t, sim.error, 2.5)
    for key in ("rms", "rms_second_half", "rms_after_1s", "rms_after_2s"):
        np.testing.assert_array_equal(ours[key], ref[key])
    np.testing.assert_array_equal(ours["peak_torque"], tracking_metrics(sim)["peak_torque"])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"band": 0.0}, "band = 0.0: must be > 0"),
        ({"band": math.nan}, "band = nan"),
        ({"window": (2.0, 1.0)}, r"window = \(2.0, 1.0\): need start < end"),
    ],
)
def test_metric_option_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        compute_metrics(np.arange(3.0), np.zeros((3, 1)), np.zeros((3, 1)), **kwargs)


def test_metric_shape_errors() -> None:
    with pytest.raises(ConfigError, match="need"):
        compute_metrics(np.arange(3.0), np.zeros((4, 3)), np.zeros((4, 3)))


# --------------------------------------------------------------------------------------------
# Runs from bags


def test_load_run_pairs_by_stamp_and_leaves_the_final_state_out(bag3: Path) -> None:
    run = load_run(bag3)
    r = known_run(3_001)
    assert run.joints == JOINTS
    assert len(run) == 3_000  # 3 001 states: the last one only closes the last period
    assert run.duration == 3.0
    assert run.alignment == "stamp" and run.tau_source == "commanded"
    assert run.controller == "fotsmc_pid" and run.label == "fotsmc_pid"
    np.testing.assert_array_equal(run.t, r["t"][:3000])
    np.testing.assert_array_equal(run.error, r["q"][:3000] - r["ref_q"][:3000])
    np.testing.assert_array_equal(run.tau, r["tau"][:3000])
    np.testing.assert_array_equal(run.joint("joint2")["tau"], r["tau"][:3000, 1])
    with pytest.raises(BagReadError, match="no joint 'joint9'"):
        run.joint("joint9")
    full = load_run(bag3, include_last=True, torque="measured")
    assert len(full) == 3_001
    assert full.tau_source == "measured"
    np.testing.assert_array_equal(full.tau, r["effort"])


def test_load_run_interpolates_a_reference_on_another_clock(tmp_path: Path) -> None:
    """A user's robot: states and references stamped independently (0.5 ms apart)."""
    n = 1000
    stamps = np.arange(n) * H_NS
    t = stamps / 1e9
    lin = np.column_stack((t, 2 * t, -t))
    bag = tmp_path / "two_clocks"
    store = get_typestore(Stores.ROS2_JAZZY)
    ty = store.types
    js = "sensor_msgs/msg/JointState"

    def msg(stamp: int, names, pos, eff) -> bytes:
        header = ty["std_msgs/msg/Header"](
            stamp=ty["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9),
            frame_id="",
        )
        m = ty[js](header=header, name=list(names), position=pos, velocity=pos, effort=eff)
        return bytes(store.serialize_cdr(m, js))

    with BagWriter(bag) as w:
        w.add_topic("/joint_states", js, offered_qos_profiles=[QosProfile()])
        w.add_topic("/controller/reference", js, offered_qos_profiles=[QosProfile()])
        for k in range(n):
            w.write("/joint_states", msg(int(stamps[k]), JOINTS, lin[k] + 0.01, np.ones(3)), k)
            # The reference lists the joints in another order, half a period later.
            half = int(stamps[k]) + H_NS // 2
            perm = [2, 0, 1]
            ref = np.array(lin[k] + lin[1] / 2)  # the linear reference at t + 0.5 ms
            w.write(
                "/controller/reference",
                msg(half, [JOINTS[i] for i in perm], ref[perm], np.full(3, 5.0)),
                k,
            )
    run = load_run(bag)
    assert run.alignment == "interpolated"
    assert len(run) == n - 2  # the first state is before the first reference; last left out
    np.testing.assert_allclose(run.error, 0.01, atol=1e-12)
    np.testing.assert_allclose(run.tau, 5.0)


def test_analyze_several_bags_gives_one_table(tmp_path: Path, bag3: Path) -> None:
    other = write_known(tmp_path / "other", 2_001, controller="fotsmc")
    same = write_known(tmp_path / "again", 2_001, controller="fotsmc_pid")
    result = analyze_bags([bag3, other, same], out=None, window=(1.0, 2.0))
    assert [m.label for m in result.metrics] == [
        "fotsmc_pid (run3)", "fotsmc", "fotsmc_pid (again)",
    ]  # fmt: skip
    table = result.table
    assert "| controller | joint1 | joint2 | joint3 | sum |" in table
    assert "| fotsmc |" in table and "| fotsmc_pid (run3) |" in table
    assert "window 1 <= t < 2 s" in table
    assert result.files == ()
    m = result.metrics[1]
    np.testing.assert_allclose(m.column("rms_window"), A / math.sqrt(2), rtol=1e-12)
    assert format_table([]) == ""


def test_a_bag_without_a_joint_of_the_first_is_an_error(tmp_path: Path, bag3: Path) -> None:
    with pytest.raises(BagReadError, match="has no joint 'wrist'"):
        analyze_bags([bag3], joints=("joint1", "wrist"))


def test_missing_reference_topic(tmp_path: Path) -> None:
    bag = write_known(tmp_path / "noref", 100, reference=False)
    with pytest.raises(TopicNotFoundError, match="no topic '/controller/reference'"):
        load_run(bag)
    with pytest.raises(ConfigError, match="torque = 'x'"):
        load_run(bag, torque="x")


# --------------------------------------------------------------------------------------------
# End to end: a 60 s, 1 kHz bag


def test_60s_bag_end_to_end(bag60: Path, tmp_path: Path) -> None:
    out = tmp_path / "analysis"
    started = time.perf_counter()
    result = analyze_bags([bag60], out=out, window=(10.0, 20.0))
    elapsed = time.perf_counter() - started
    assert elapsed < 20.0, elapsed  # the benchmark (benchmarks/bench_analysis.py) holds <= 5 s
    names = sorted(p.name for p in result.files)
    assert names == sorted(["metrics.json", "metrics.csv", "table.md", "tracking.png",
                            "error.png", "torque.png"])  # fmt: skip
    for png in ("tracking.png", "error.png", "torque.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "metrics.json").read_text())
    bag = doc["bags"]["fotsmc_pid"]
    assert bag["samples"] == 60_000 and bag["duration_s"] == 60.0
    j2 = bag["joints"]["joint2"]
    assert j2["rms"] == pytest.approx(math.sqrt((1000 * E0**2 + 29_500 * A[1] ** 2) / 60_000))
    assert j2["rms_second_half"] == pytest.approx(A[1] / math.sqrt(2), rel=1e-12)
    assert j2["rms_window"] == pytest.approx(A[1] / math.sqrt(2), rel=1e-12)
    assert j2["max_abs_error"] == pytest.approx(E0)
    assert j2["settling_time"] == pytest.approx(1.0)
    assert j2["peak_torque"] == pytest.approx(40.75)
    assert j2["chattering_index"] == pytest.approx(1.5)
    assert j2["torque_reversals"] == 58_999
    assert set(j2) == set(METRICS)
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [r["joint"] for r in rows] == list(JOINTS)
    assert float(rows[0]["rms_second_half"]) == pytest.approx(A[0] / math.sqrt(2))
    table = (out / "table.md").read_text()
    assert "### RMS position error (rad), whole run (60 s)" in table
    # t >= 2 s, second half and window: A / sqrt(2) per joint and their sum, 4 digits.
    assert table.count("| fotsmc_pid | 0.0007071 | 0.001414 | 0.002828 | 0.00495 |") == 3
    assert "### RMS position error (rad), t >= 2 s (the paper's tables)" in table


# --------------------------------------------------------------------------------------------
# The command line


def test_cli_analyze_prints_the_table_and_writes_beside_the_bag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_known(tmp_path / "runs" / "demo", 1_501)
    # One default with tde demo: <bag>_analysis beside the bag (issue 23, item 9).
    assert default_output_dir(bag) == (tmp_path / "runs" / "demo_analysis").absolute()
    assert default_output_dir(bag / "demo_0.mcap") == default_output_dir(bag)
    assert main(["analyze", str(bag), "--band", "0.06", "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "### Settling time to |e| <= 0.06 rad" in out
    assert "| fotsmc_pid | 0 | 0 | 0 |" in out  # E0 = 0.05 is inside a 0.06 band
    files = sorted(p.name for p in (tmp_path / "runs" / "demo_analysis").iterdir())
    assert files == ["metrics.csv", "metrics.json", "table.md"]


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--window", "3", "1"], "--window 3 1: need START < END"),
        (["--reference-topic", "/nope"], "no topic '/nope'"),
        (["--band", "-1"], "band = -1.0"),
    ],
)
def test_cli_analyze_errors_are_one_line(
    bag3: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list, match: str
) -> None:
    assert main(["analyze", str(bag3), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tde analyze: ")
    assert match in err[0]


def test_cli_analyze_not_a_bag_and_unwritable_output(
    bag3: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["analyze", str(tmp_path / "missing")]) == 2
    assert "no such file or directory" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["analyze", str(bag3), "--out", str(blocker / "sub"), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tde analyze: cannot write the analysis into")
    with pytest.raises(OutputError):
        analyze_bags([bag3], out=blocker / "sub", figures=False)


def test_analyze_run_settings_and_json(bag3: Path) -> None:
    m = analyze_run(load_run(bag3), band=0.2, chatter_from=0.0)
    assert m.settings == {"window": None, "band": 0.2, "chatter_from": 0.0}
    d = m.to_dict()
    assert d["joints"]["joint1"]["rms_window"] is None  # NaN -> null in JSON
    assert d["joints"]["joint1"]["settling_time"] == 0.0
    json.dumps(d, allow_nan=False)


# --------------------------------------------------------------------------------------------
# A run recorded by the real nodes matches tde sim


@pytest.mark.ros
def test_recorded_demo_analysis_matches_the_simulation(tmp_path: Path) -> None:
    """``tde demo`` then ``tde analyze``: the numbers of ``tde sim`` for the same run to
    rounding (the bag has one more state, the final one, which the analysis leaves out)."""
    from tde_control.nodes.demo import run_loop

    bag = tmp_path / "demo"
    run = run_loop("fotsmc_pid", "stribeck", 1.5, bag, domain_id=200 + os.getpid() % 10,
                   timeout=120)  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    rec = load_run(bag)
    sim = simulate("fotsmc_pid", "stribeck", 1.5)
    assert len(rec) == len(sim.t) == 1500
    ours = analyze_run(rec)
    expected = tracking_metrics(sim)
    for key in ("rms", "rms_second_half", "rms_after_1s", "peak_torque"):
        np.testing.assert_allclose(ours.column(key), expected[key], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rec.tau, sim.tau_cmd, rtol=0, atol=1e-9)
    # And through the command line, figures included.
    assert main(["analyze", str(bag), "--out", str(tmp_path / "an")]) == 0
    assert {p.name for p in (tmp_path / "an").iterdir()} >= {"tracking.png", "torque.png"}


def test_an_incomplete_recording_says_so_in_the_table_and_metrics_json(tmp_path: Path) -> None:
    """States missing in gaps are counted from the stamps (issue 23, item 1): in the table's
    first line, the run's note and metrics.json; a complete bag says nothing. States missing at
    the start need the plant's status (its first stamp): test/ros/test_recorder_node.py."""
    r = known_run(3_001)
    keep = np.r_[0:1000, 1040:2000, 2001:3001]  # 40 + 1 states lost
    bag = write_loop_bag(
        tmp_path / "gappy", r["stamp"][keep], JOINTS, *(r[k][keep] for k in
        ("q", "qd", "effort", "ref_q", "ref_qd", "tau")), custom_data={"controller": "pd"},
    )  # fmt: skip
    result = analyze_bags([bag], out=tmp_path / "out", figures=False)
    assert result.table.startswith("**Incomplete recording** (pd: 41 states missing in gaps)")
    assert "INCOMPLETE: 41 states missing in gaps" in result.table
    data = json.loads((tmp_path / "out" / "metrics.json").read_text())
    completeness = data["bags"]["pd"]["completeness"]
    assert completeness == {
        "complete": False,
        "missing_at_start": None,
        "missing_in_gaps": 41,
        "cut_short": "",
    }
    whole = analyze_bags([write_known(tmp_path / "whole", 3_001)], figures=False)
    assert "Incomplete" not in whole.table and "INCOMPLETE" not in whole.table
    assert whole.runs[0].complete
