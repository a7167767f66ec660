"""The seams between the layers, read from the code's own imports (every import, also those
inside functions): the hardware side never builds on the simulator, and the navigation core
knows neither (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "backend" / "rowpilot"
#: "None over ~500 lines": a little over is allowed where the cut would split one job.
LONGEST_LINES = 560


def _imports(path: Path) -> set[str]:
    """Every module a file imports, absolute (``from . import x`` resolved)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = ".".join(("rowpilot", *path.relative_to(PACKAGE).parent.parts))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                out.add(f"{base}.{node.module}" if node.module else base)
            elif node.module:
                out.add(node.module)
    return out


def _files(*parts: str) -> list[Path]:
    files: list[Path] = []
    for part in parts:
        p = PACKAGE / part
        files.extend(sorted(p.rglob("*.py")) if p.is_dir() else [p])
    return files


def _offending(files: list[Path], forbidden: tuple[str, ...]) -> list[str]:
    return [
        f"{f.relative_to(PACKAGE)} imports {m}"
        for f in files
        for m in sorted(_imports(f))
        if any(m == x or m.startswith(x + ".") for x in forbidden)
    ]


def test_the_hardware_side_never_imports_the_simulator():
    assert _offending(_files("hw"), ("rowpilot.sim",)) == []


@pytest.mark.parametrize(
    "part",
    [
        "robot.py",
        "devices.py",
        "step.py",
        "navigator.py",
        "supervisor.py",
        "behaviours",
        "planning",
        "geometry",
        "control",
    ],
)
def test_the_navigation_core_imports_no_device_and_no_simulator(part):
    assert _offending(_files(part), ("rowpilot.hw", "rowpilot.sim", "rowpilot.api")) == []


@pytest.mark.parametrize("part", ["planning", "field", "route_check", "survey"])
def test_the_deliberate_layer_never_imports_the_reactive_one(part):
    # The mission, the field and the route are planned without the behaviours, the supervisor
    # or the loop that runs them (FollowHeadlandPath calls the turn generator, not the reverse).
    reactive = ("rowpilot.behaviours", "rowpilot.supervisor", "rowpilot.navigator")
    assert _offending(_files(part), (*reactive, "rowpilot.live", "rowpilot.step")) == []


@pytest.mark.parametrize("part", ["behaviours", "supervisor.py", "navigator.py", "step.py"])
def test_behaviours_and_the_supervisor_know_no_server_store_device_or_simulator(part):
    forbidden = ("rowpilot.api", "rowpilot.runs", "rowpilot.hw", "rowpilot.sim", "rowpilot.live")
    offending = _offending(_files(part), forbidden)
    # The step records its samples into the run's statistics (pure data, no store).
    assert [o for o in offending if o != "step.py imports rowpilot.runs.stats"] == []


def test_the_served_loop_knows_no_device_and_no_simulator():
    # It drives whatever robot the composition root made: what it asks of one is the protocol.
    assert _offending(_files("live"), ("rowpilot.hw", "rowpilot.sim", "rowpilot.compose")) == []


def test_a_runs_statistics_are_plain_data():
    assert _offending(_files("runs/stats.py"), ("rowpilot",)) == []


def test_the_simulator_builds_on_no_runner():
    # The simulated world and its devices: neither the loops that drive it nor the place that
    # chooses it.
    runners = ("rowpilot.live", "rowpilot.headless", "rowpilot.api", "rowpilot.compose")
    assert _offending(_files("sim"), (*runners, "rowpilot.cli")) == []


#: What makes a robot: only ``compose`` calls them (and the module that defines each).
ROBOT_MAKERS = {
    "SimRobot": "sim/robot.py",
    "ProtocolSimRobot": "sim/protocol_robot.py",
    "HardwareRobot": "hw/robot.py",
    "hardware_robot": "hw/robot.py",
}


def test_the_robot_is_chosen_in_one_place():
    calls = []
    for f in _files("."):
        rel = str(f.relative_to(PACKAGE))
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call):
                fn = node.func
                name = fn.id if isinstance(fn, ast.Name) else getattr(fn, "attr", None)
                if name in ROBOT_MAKERS and rel not in ("compose.py", ROBOT_MAKERS[name]):
                    calls.append(f"{rel}:{node.lineno} {name}")
    assert calls == []


def test_the_field_model_builds_on_no_plan():
    # A field is what was surveyed; the passes and the route are planned on it.
    planned = ("rowpilot.planning", "rowpilot.route_check", "rowpilot.survey")
    assert _offending(_files("field"), planned) == []


def test_vision_never_imports_the_behaviours():
    forbidden = ("rowpilot.behaviours", "rowpilot.supervisor", "rowpilot.navigator")
    assert _offending(_files("vision"), forbidden) == []


def test_no_hand_written_module_is_over_about_500_lines():
    # Files by job (issue 14): a module over ~500 lines does more than one.
    long = {
        str(f.relative_to(PACKAGE)): n
        for f in _files(".")
        if (n := len(f.read_text(encoding="utf-8").splitlines())) > LONGEST_LINES
    }
    assert long == {}


def test_the_check_reads_imports_inside_functions_too():
    # compose.py imports the protocol robot inside a function: the check must see it.
    assert "rowpilot.sim.protocol_robot" in _imports(PACKAGE / "compose.py")
