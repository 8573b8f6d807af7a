"""The functional core never imports rclpy (STYLE.md point 1).

Every core module is imported in a fresh interpreter in which ``rclpy`` and the message packages
are made unimportable; only ``*.nodes`` modules may need them.
"""

import pkgutil
import subprocess
import sys

import sim_plant
import tde_control

BLOCKER = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        root = name.split('.')[0]
        if root in {'rclpy', 'sensor_msgs', 'std_msgs', 'rosgraph_msgs', 'diagnostic_msgs'}:
            raise ImportError('blocked for the core-boundary test: ' + name)
        return None
sys.meta_path.insert(0, _Block())
import importlib
for name in sys.argv[1:]:
    importlib.import_module(name)
print('imported', len(sys.argv) - 1)
"""


def _core_modules():
    names = []
    for pkg in (tde_control, sim_plant):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if ".nodes" not in info.name:
                names.append(info.name)
    return names


def test_core_imports_without_rclpy():
    names = _core_modules()
    assert "sim_plant.puma560" in names
    assert "tde_control.control.trajectory" in names
    result = subprocess.run(
        [sys.executable, "-c", BLOCKER, *names], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert f"imported {len(names)}" in result.stdout
