"""The benchmark suite's quick mode runs and writes its report (benchmarks are not tests)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_benchmark_quick_mode_writes_report(tmp_path):
    out = tmp_path / "PERFORMANCE.md"
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    text = out.read_text()
    assert "| plant RK4 step, friction=stribeck |" in text
    for executor in ("single", "events"):  # every law beside PD on both executors
        assert f"| ROS lock-step, fotsmc_pid, {executor} executor, 1 s x 1 |" in text
    for chunks in ("768 KiB or 0.5 s (default)", "768 KiB only"):  # against size-only chunks
        row = f"| recorder, real-time loop 2 s, 3 loop topics at 1 kHz, chunks closed at {chunks} |"
        assert f"{row} lost 0 of" in text
    assert "| recorder CPU share, chunks closed at 0.5 s / at 768 KiB only, same load |" in text
    for label in ("defaults", "deployment.md settings"):  # issue 22's real-time target
        assert f"real-time loop, plant + controller + recorder, 2 s at 1 kHz, {label}:" in text
    assert "RTB Puma560 RK4 step" in text  # measured, or 'not installed' without [bench]
    assert "Machine:" in text
    # The raw results are saved beside the page, and --render rebuilds the page from them alone.
    rendered = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--render", "--out", str(out)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert rendered.returncode == 0, rendered.stderr
    assert out.read_text() == text
