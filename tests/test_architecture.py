"""The layering of docs/architecture.md as import-linter contracts (pyproject.toml), run in pytest."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("importlinter", reason="import-linter is in the test extra")

REPO = Path(__file__).resolve().parents[1]


def lint(config: Path, cwd: Path, path: list[Path]) -> subprocess.CompletedProcess:
    code = ("import sys; from importlinter.cli import lint_imports_command; "
            f"sys.argv = ['lint-imports', '--config', {str(config)!r}, '--no-cache']; "
            "lint_imports_command()")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(p) for p in path))
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_the_project_keeps_its_architecture_contracts():
    res = lint(REPO / "pyproject.toml", REPO, [REPO])
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 kept, 0 broken" in res.stdout


def test_the_module_level_contract_sees_chains_and_ignores_lazy_imports(tmp_path):
    pkg = tmp_path / "fake"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "cli.py").write_text("from fake import helper\n")
    (pkg / "helper.py").write_text("import json\n")                 # the chain cli -> helper -> json
    (pkg / "gui.py").write_text(textwrap.dedent("""\
        from typing import TYPE_CHECKING
        if TYPE_CHECKING:
            import json
        def run():
            import json
            return json
        """))
    config = tmp_path / "contracts.toml"
    config.write_text(textwrap.dedent("""\
        [tool.importlinter]
        root_packages = ["fake"]
        include_external_packages = true
        contract_types = ["module_level_forbidden: import_contracts.ModuleLevelForbiddenContract"]
        [[tool.importlinter.contracts]]
        name = "gui"
        type = "module_level_forbidden"
        source_modules = ["fake.gui"]
        forbidden_modules = ["json"]
        [[tool.importlinter.contracts]]
        name = "cli"
        type = "module_level_forbidden"
        source_modules = ["fake.cli"]
        forbidden_modules = ["json"]
        """))
    res = lint(config, tmp_path, [tmp_path, REPO / "tests"])
    assert res.returncode == 1, res.stdout + res.stderr
    assert "gui KEPT" in res.stdout and "cli BROKEN" in res.stdout
    assert "fake.cli -> fake.helper -> json" in res.stdout
