"""companion.perception's modules import in one direction: loading -> onnx_runtime -> detector -> model."""

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[2] / "companion" / "perception"
ORDER = ["loading", "onnx_runtime", "detector"]  # a module may import only those after it


def _perception_imports(module: str) -> set[str]:
    tree = ast.parse((PKG / f"{module}.py").read_text())
    names = set()
    for node in ast.walk(tree):  # deferred imports inside functions count too
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("companion.perception."):
            names.add(node.module.rsplit(".", 1)[1])
    return names


def test_no_import_circle_between_detector_onnx_runtime_and_loading():
    for i, module in enumerate(ORDER):
        above = set(ORDER[: i + 1])
        assert not (_perception_imports(module) & above), (
            f"{module} imports {_perception_imports(module) & above}"
        )


def test_each_module_imports_first_in_a_fresh_interpreter():
    for module in ORDER:
        code = f"import companion.perception.{module} as m; print(m.__name__)"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
