"""The layers, read from the source (every import, those inside functions too):

    ftc_stack                                   CLI, scenarios, campaigns, offline loop: anything below
    plant_service  fcc_service  detector_service  ground_station     only the two layers below, never each other
    ftc_aircraft                                the shared aircraft description: only ftc_bus
    ftc_bus                                     the bus, messages, codec: nothing of the project
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SERVICES = ("plant_service", "fcc_service", "detector_service", "ground_station")
ALLOWED = {"ftc_bus": set(), "ftc_aircraft": {"ftc_bus"},
           **{service: {"ftc_bus", "ftc_aircraft"} for service in SERVICES}}
PROJECT = {*ALLOWED, "ftc_stack"}


def imports(package: str, root: Path = ROOT) -> list[tuple[str, int, str]]:
    """(file, line, imported project package) of every import in the package."""
    found = []
    for path in sorted((root / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            found += [(str(path.relative_to(root)), node.lineno, name.split(".")[0]) for name in names
                      if name.split(".")[0] in PROJECT and name.split(".")[0] != package]
    return found


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_each_layer_imports_only_the_layers_below_it(package):
    wrong = [f"{file}:{line} imports {imported}" for file, line, imported in imports(package)
             if imported not in ALLOWED[package]]
    assert not wrong, f"{package} may import only {sorted(ALLOWED[package]) or 'nothing of the project'}:\n" + \
        "\n".join(wrong)


def test_the_check_sees_imports_inside_functions(tmp_path):
    """The check itself: an import hidden in a function body is found."""
    package = tmp_path / "fcc_service"
    package.mkdir()
    (package / "x.py").write_text("def f():\n    from plant_service import trim\n    return trim\n")
    assert imports("fcc_service", tmp_path) == [(str(Path("fcc_service") / "x.py"), 2, "plant_service")]


ASSEMBLED = ("DamageDetector(", "bank_for(", "monitor_for(", "output_check_for(", "kinematic_bank_for(",
             "TrimFollower(")


def test_the_detectors_are_assembled_in_one_place():
    """detector_service/system.py builds the detector bank; the node, the offline loop and the
    calibration use it (a second assembly drifts: the offline loop once never ran the output check)."""
    builders = {"detector_service/system.py"} | {f"detector_service/{m}.py" for m in (
        "core", "sensor_bank", "actuator_monitor", "output_sensor", "kinematic_bank")}   # where each is defined
    wrong = [f"{path.relative_to(ROOT)}: {call}" for package in ("detector_service", "ftc_stack", "ground_station")
             for path in sorted((ROOT / package).rglob("*.py")) if str(path.relative_to(ROOT)) not in builders
             for call in ASSEMBLED if call in path.read_text()]
    assert not wrong, "detectors built outside detector_service/system.py:\n" + "\n".join(wrong)
