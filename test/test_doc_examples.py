"""Every Python example of the README and of docs/*.md runs as written.

Each fenced ``python`` block is executed in a fresh interpreter whose working directory holds
the bags the examples name (``runs/pid``, ``runs/fotsmc``, ``runs/paper_case1``: in-process runs
written as the loop records them, ``write_sim_bag``). An example fails the test if it raises.
The AFONTSMC candidates script of docs/afontsmc.md must also print the table of that page, row
for row.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from tde_control.experiments.bag_export import write_sim_bag
from tde_control.experiments.sim import simulate

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^( *)```python\n(.*?)^\1```$", re.S | re.M)


def _examples() -> list[tuple[str, str]]:
    out = []
    for doc in DOCS:
        for i, m in enumerate(FENCE.finditer(doc.read_text())):
            indent = len(m.group(1))
            code = "\n".join(line[indent:] for line in m.group(2).splitlines())
            out.append((f"{doc.relative_to(ROOT)}#{i + 1}", code))
    return out


EXAMPLES = _examples()


def test_the_docs_have_examples() -> None:
    names = [name for name, _ in EXAMPLES]
    assert any(n.startswith("README.md") for n in names)
    assert len(EXAMPLES) >= 5, names


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("examples")
    write_sim_bag(simulate("fotsmc_pid", "stribeck", 3.0), root / "runs" / "pid")
    write_sim_bag(simulate("fotsmc", "stribeck", 3.0), root / "runs" / "fotsmc")
    write_sim_bag(simulate("fotsmc_pid", "none", 1.0), root / "runs" / "paper_case1")
    return root


@pytest.mark.parametrize(("name", "code"), EXAMPLES, ids=[n for n, _ in EXAMPLES])
def test_example_runs(name: str, code: str, workdir: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=workdir,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, f"{name} failed:\n{result.stderr[-3000:]}"
    if "# afontsmc-candidates" in code:
        page = (ROOT / "docs" / "afontsmc.md").read_text().splitlines()
        rows = [line for line in result.stdout.splitlines() if line.startswith("| ")]
        assert len(rows) > 10
        missing = [row for row in rows if row not in page]
        assert missing == [], "docs/afontsmc.md does not show these rows:\n" + "\n".join(missing)
