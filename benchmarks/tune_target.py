"""The tuning target of issue 15, item 4, measured: FOTSMC-PID under Stribeck friction with the
PUMA 560 drive limits, tuned by ``tde tune config/tuning/fotsmc_pid.yaml`` on this machine.

``python benchmarks/tune_target.py [--from DIR]`` runs the tuning into a new directory under
``runs/`` (about 20 minutes on two cores), or reads the result of one already run (``--from``),
and checks it against the targets: whole-run RMS sum <= 0.038 rad, second-half sum <= 1e-3 rad,
no commanded torque beyond the limits after 0.5 s, within 20 minutes wall. Prints one line per
target and the report scenarios (no friction, 2.5 kg payload); exits 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "config" / "tuning" / "fotsmc_pid.yaml"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--from", dest="source", type=Path, default=None,
                        help="an existing result directory of the spec")  # fmt: skip
    args = parser.parse_args()
    out = args.source
    if out is None:
        out = ROOT / "runs" / f"tune_target_{time.strftime('%Y%m%d_%H%M%S')}"
        tde = Path(sys.executable).with_name("tde")
        subprocess.run([str(tde), "tune", str(SPEC), "--out", str(out)], check=False)
    best = json.loads((out / "best.json").read_text())
    row = best["scenarios"]["stribeck"]
    wall = best["elapsed_s"] / 60
    checks = [
        ("whole-run RMS sum (rad)", row["rms_sum"], "<=", 0.038),
        ("second-half RMS sum (rad)", row["rms_second_half_sum"], "<=", 1e-3),
        ("largest |command| / limit for t >= 0.5 s", row["late_limit_ratio"], "<=", 1.0),
        ("wall time (min)", wall, "<=", 20.0),
    ]
    missed = 0
    print(f"{out}: trial {best['trial']} of {best['trials']}, feasible {best['feasible']}")
    for label, value, _, bound in checks:
        ok = value <= bound
        missed += not ok
        print(f"  {label:<42s} {value:.6g}  (target <= {bound:g}: {'met' if ok else 'MISSED'})")
    for name, r in best["scenarios"].items():
        print(
            f"  scenario {name:<14s} RMS sum {r['rms_sum']:.5f}, t >= 2 s "
            f"{r['rms_after_2s_sum']:.3e}, second half {r['rms_second_half_sum']:.3e}, "
            f"peak {r['peak_torque_max']:.1f} N m, late ratio {r['late_limit_ratio']:.3f}"
        )
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
