"""The package's import structure: one torch-free home for the config dataclasses, plain imports in
``ganvo_lite.models`` (no module-level ``__getattr__`` anywhere in the package), ``PRESETS`` defined once."""
import ast
import os
import subprocess
import sys
from pathlib import Path

import ganvo_lite.config
import ganvo_lite.models

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def test_config_module_imports_no_torch():
    probe = "import sys, ganvo_lite.config as c; c.Config.preset('kitti'); print('torch' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", probe], cwd=REPO, env=ENV, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "False", proc.stdout + proc.stderr


def test_models_package_lists_its_networks():
    names = dir(ganvo_lite.models)
    for name in ("DepthNet", "Encoder", "Generator", "Discriminator", "PoseRegressor", "ModelConfig", "build_models"):
        assert name in names and name in ganvo_lite.models.__all__, name
    assert ganvo_lite.models.ModelConfig is ganvo_lite.config.ModelConfig
    assert ganvo_lite.models.PRESETS is ganvo_lite.config.PRESETS


def _module_level(tree):
    return [n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.Assign, ast.AnnAssign))]


def test_no_module_getattr_and_presets_defined_once():
    getattrs, presets = [], []
    for path in sorted((REPO / "ganvo_lite").rglob("*.py")):
        for node in _module_level(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name == "__getattr__":
                getattrs.append(str(path))
            targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
            if any(isinstance(t, ast.Name) and t.id == "PRESETS" for t in targets):
                presets.append(str(path.relative_to(REPO)))
    assert getattrs == []
    assert presets == ["ganvo_lite/config.py"]
    assert not (REPO / "ganvo_lite" / "models" / "config.py").exists()
