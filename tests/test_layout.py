"""The package's layering (docs/development.md): feature modules import only the base layer's
interfaces, and no underscored name crosses a module boundary."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "jaxik"
BASE = {"_numerics", "_validation", "_manipulator", "_robot_file", "_constraints", "_interference", "_matrix3", "_legs", "_closure", "_jacobians", "_criteria",
        "_orientation_search", "_io", "_display", "_memory", "_contour", "_units", "_config"}
FEATURES = {"_ik", "_fk", "_position", "_trajectory", "_calibration", "_workspace", "_statics", "_area", "design", "plot", "cli", "_entry"}
#: Feature-to-feature imports of public functions, each named here on purpose.
ALLOWED = {("_workspace", "_ik", "ik"), ("plot", "_ik", None), ("plot", "_position", None), ("plot", "_workspace", None),
           ("plot", "_jacobians", None), ("plot", "_area", None), ("plot", "_statics", None), ("design", "_area", None),
           ("_entry", "cli", None)}


def _imports(path):
    """(module imported, name or None) for every relative import of one file."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module is None:  # from . import _ik
                yield from ((a.name, None) for a in node.names)
            else:
                yield from ((node.module, a.name) for a in node.names)


def test_every_module_is_placed_in_a_layer():
    modules = {p.stem for p in PACKAGE.glob("*.py")} - {"__init__", "__main__"}
    assert modules <= BASE | FEATURES, modules - BASE - FEATURES


def test_no_private_names_cross_modules_and_features_use_the_base_layer():
    bad = []
    for path in PACKAGE.glob("*.py"):
        me = path.stem
        for module, name in _imports(path):
            if name is not None and name.startswith("_"):
                bad.append(f"{me} imports private {module}.{name}")
            if me in BASE and module in FEATURES:
                bad.append(f"base module {me} imports feature module {module}")
            if me in FEATURES and module in FEATURES and me != "cli" and (me, module, name) not in ALLOWED \
                    and (me, module, None) not in ALLOWED:
                bad.append(f"feature {me} imports {module}.{name}")
    assert not bad, "\n".join(bad)
