"""Generate ``docs/parameters.md`` from the law schemas (STYLE.md point 5: one schema, several
consumers). ``python -m tde_control.docgen > docs/parameters.md``; a test fails when the
committed file is stale.
"""

from __future__ import annotations

import sys

from tde_control.control.laws import LAWS
from tde_control.control.parameters import read_controller_config

__all__ = ["render_parameters"]


def _default(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def render_parameters() -> str:
    """Markdown tables of every law parameter: ROS name, type, allowed values, default."""
    config = read_controller_config()
    lines = [
        "# Control-law parameters",
        "",
        "Generated from the schemas (`SPECS` of each law in `tde_control/control/laws/`) and the",
        "defaults of `config/controllers.yaml` by `python -m tde_control.docgen > "
        "docs/parameters.md`;",
        "do not edit by hand (a test checks it is current). On the controller node each",
        "parameter is `<law>.<name>`; the law is chosen by `controller` (default "
        f"`{config.get('controller')}`). `vector` = one double per joint (a diagonal gain).",
        "",
    ]
    for name, cls in LAWS.items():
        lines += [
            f"## `{name}`",
            "",
            "| parameter | type | allowed | default | description |",
            "|---|---|---|---|---|",
        ]
        section = config.get(name, {})
        for spec in cls.SPECS:
            unit = f" [{spec.unit}]" if spec.unit else ""
            lines.append(
                f"| `{name}.{spec.name}` | {spec.kind} | {spec.allowed()} | "
                f"{_default(section.get(spec.name))} | {spec.description}{unit} |"
            )
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(render_parameters())
