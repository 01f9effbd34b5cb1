"""The nodes' parameter tables of docs/ros_interface.md, made from the nodes' own PARAMETERS,
so that the page says what `ros2 param describe` says (`qvs-nav report --interface` writes them;
a test checks the page)."""

import importlib
from pathlib import Path

NODES = ("sim_camera_robot", "memory_server", "path_planner", "tracker", "servo_controller")
MARKERS = (
    "<!-- parameters: made by `qvs-nav report --interface`, do not edit -->",
    "<!-- end of parameters -->",
)


def _cell(value) -> str:
    return f"`{value!r}`" if not isinstance(value, str) else f"`{value}`" if value else "`''`"


def parameters_markdown() -> str:
    """One table per node: parameter, default, range or values, run time, description."""
    out = []
    for node in NODES:
        params = importlib.import_module(f"qvs_nav.ros.{node}").PARAMETERS
        out += [
            f"**{node}**",
            "",
            "| parameter | default | range / values | at run time | meaning |",
            "|---|---|---|---|---|",
        ]
        for name, p in params.items():
            limits = (
                f"[{p.range[0]}, {p.range[1]}]"
                if p.range
                else ", ".join(map(str, p.choices))
                if p.choices
                else p.constraint
            )
            when = "applied at once" if p.dynamic else "read-only"
            out.append(
                f"| `{name}` | {_cell(p.default)} | {limits} | {when} | "
                f"{p.description.replace('|', chr(92) + '|')} |"
            )
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def refresh(page: Path) -> bool:
    """Write the tables between the page's markers; whether it had them."""
    text = page.read_text()
    start, end = text.find(MARKERS[0]), text.find(MARKERS[1])
    if start < 0 or end < 0:
        return False
    page.write_text(text[: start + len(MARKERS[0])] + "\n" + parameters_markdown() + text[end:])
    return True
