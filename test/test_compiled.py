"""The compiled kernels' cache (tde_control.compiled): keyed by every kernel file, so a change
of a callee in another file (rk4_step -> forward_acceleration) cannot leave a stale copy."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

import tde_control
from tde_control.compiled import KERNEL_FILES, kernel_cache_dir
from tde_control.control.laws import make_law
from tde_control.control.trajectory import PaperTrajectory

ROOT = Path(tde_control.__file__).resolve().parent.parent


def test_every_file_with_a_kernel_is_listed() -> None:
    using = {
        path.relative_to(ROOT).as_posix()
        for package in ("tde_control", "sim_plant")
        for path in (ROOT / package).rglob("*.py")
        if re.search(r"^from tde_control\.compiled import .*\bjit\b", path.read_text(), re.M)
    }
    assert using, "no kernel found: the scan is broken"
    assert using | {"tde_control/compiled.py"} == set(KERNEL_FILES)


def test_the_cache_directory_changes_with_any_kernel_file(tmp_path: Path) -> None:
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    first = kernel_cache_dir(tmp_path / "cache", [a, b])
    assert kernel_cache_dir(tmp_path / "cache", [a, b]) == first
    assert first.parent == tmp_path / "cache"
    b.write_text("y = 3\n")  # the callee's file, not the caller's
    assert kernel_cache_dir(tmp_path / "cache", [a, b]) != first
    b.write_text("y = 2\n")
    assert kernel_cache_dir(tmp_path / "cache", [a, b]) == first


def test_kernels_are_cached_under_numba_cache_dir(tmp_path: Path) -> None:
    code = (
        "import numpy as np\n"
        "from tde_control.compiled import compile_kernels\n"
        "compile_kernels()\n"
        "from sim_plant.simulator import Simulator\n"
        "Simulator()\n"
        "from tde_control.control.laws import make_law\n"
        "from tde_control.control.trajectory import PaperTrajectory\n"
        "law = make_law('fotsmc_pid')\n"
        "law.step(np.zeros(3), np.zeros(3), PaperTrajectory().evaluate(0.0))\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=300)
    (directory,) = tmp_path.iterdir()
    expected = kernel_cache_dir(tmp_path, [ROOT / name for name in KERNEL_FILES])
    assert directory == expected
    indexed = {p.name.split(".")[0] for p in directory.rglob("*.nbi")}
    assert {"fotsmc_pid", "simulator"} <= indexed  # the law's and the plant's kernels


def test_batched_law_terms_match_one_run_each() -> None:
    """The kernels index a (B, n) batch element by element: each run's torque is that of the
    same law run alone (bit for bit), from strided state views too, and is the sum of its
    three parts."""
    traj = PaperTrajectory()
    overrides = [{"K": [30.0, 25.0, 20.0]}, {"K": [10.0, 12.0, 14.0], "phi": 0.5}]
    batch = make_law("fotsmc_pid", 1e-3, overrides)
    alone = [make_law("fotsmc_pid", 1e-3, [o]) for o in overrides]
    q = np.array([[0.1, -0.2, 0.3], [0.05, 0.0, -0.1]])
    for k in range(50):
        ref = traj.evaluate(k * 1e-3)
        state = np.hstack((q + 1e-3 * np.sin(0.1 * k), np.cos(0.1 * k) * q))
        qk, qdk = state[:, :3], state[:, 3:]  # views with a row stride of 6, as a plant gives
        tau = batch.step(qk, qdk, ref)
        for i, law in enumerate(alone):
            np.testing.assert_array_equal(law.step(qk[i : i + 1], qdk[i : i + 1], ref)[0], tau[i])
    terms = batch.terms
    assert terms.s.shape == (2, 3)
    np.testing.assert_array_equal(terms.tau_nom + terms.tau_est + terms.tau_aug, tau)


SAME_BITS_RUNS = [(law, friction) for law in ("fotsmc_pid", "fotsmc", "afontsmc", "pd")
                  for friction in ("none", "stribeck")]  # fmt: skip


def _runs_as_arrays(chain: str) -> dict[str, np.ndarray]:
    from arms import gains_for  # test/arms.py

    from tde_control.experiments.sim import simulate

    out = {}
    for law, friction in SAME_BITS_RUNS:
        r = simulate(law, friction, 0.2)
        out[f"{law}_{friction}"] = np.hstack((r.q, r.qd, r.tau_cmd, r.tau_applied))
    traj = {"amplitude": [0.2] * 2, "omega": [1.0] * 2, "phase": [0.0] * 2, "offset": [0.0] * 2}
    r = simulate("fotsmc_pid", "stribeck", 0.2, overrides=gains_for("fotsmc_pid", 2), model=chain,
                 trajectory="sinusoid", trajectory_params=traj)  # fmt: skip
    out["chain_stribeck"] = np.hstack((r.q, r.qd, r.tau_cmd, r.tau_applied))
    return out


def test_python_and_compiled_kernels_give_the_same_bits(tmp_path: Path) -> None:
    """Every law under both frictions on the PUMA and FOTSMC-PID with Stribeck on a MuJoCo
    chain, 0.2 s (below COMPILE_AFTER_STEPS: a fresh process runs them as Python, numba not
    even imported), equal bit for bit to the same runs compiled: a process that switches to
    the compiled kernels mid-run (a node, in the background) changes nothing but the speed."""
    from arms import write_chain  # test/arms.py

    from tde_control.compiled import compile_kernels

    chain = str(write_chain(tmp_path, 2))
    out = tmp_path / "python.npz"
    code = (
        "import sys, numpy as np\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from test_compiled import _runs_as_arrays\n"
        "from tde_control.compiled import kernels_compiled\n"
        f"np.savez({str(out)!r}, **_runs_as_arrays({chain!r}))\n"
        "print(__import__('json').dumps([kernels_compiled(), 'numba' in sys.modules]))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True)  # fmt: skip
    assert json.loads(run.stdout.strip().splitlines()[-1]) == [False, False]  # Python only
    compile_kernels()
    python = np.load(out)
    for name, value in _runs_as_arrays(chain).items():
        np.testing.assert_array_equal(python[name], value, err_msg=name)


def test_kernels_state_goes_from_python_through_loading_to_compiled() -> None:
    """What a node reports as ``kernels`` on /diagnostics (the soak waits for ``compiled``)."""
    code = (
        "import json\n"
        "from tde_control.compiled import (compile_kernels_in_background, kernels_state,\n"
        "                                  wait_for_kernels)\n"
        "seen = [kernels_state()]\n"
        "compile_kernels_in_background()\n"
        "seen.append(kernels_state())\n"
        "seen.append(wait_for_kernels(120))\n"
        "seen.append(kernels_state())\n"
        "print(json.dumps(seen))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True)  # fmt: skip
    first, started, done, last = json.loads(run.stdout.strip().splitlines()[-1])
    assert first == "python"
    assert started in ("loading", "compiled")  # the thread may be done already
    assert done is True and last == "compiled"
