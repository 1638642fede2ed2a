"""An import-linter contract type: some modules must not import others *at module level*.

import-linter's own `forbidden` contract counts every import, also those inside functions; the
CLI may import Qt inside the `gui` command (lazily, when it runs), but importing `app.cli` must
not load Qt. So this contract follows only the imports that run when a module is imported
(module body, top-level `if`/`try`/`with`/class bodies; not `if TYPE_CHECKING:`), transitively.
"""
from __future__ import annotations

import ast
import importlib.util
from functools import lru_cache

from importlinter import Contract, ContractCheck, fields, output


@lru_cache(maxsize=None)
def module_level_lines(module: str) -> frozenset[int]:
    """Line numbers of the import statements of `module` that run when it is imported."""
    spec = importlib.util.find_spec(module)
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return frozenset()
    with open(spec.origin, encoding="utf-8") as fh:
        tree = ast.parse(fh.read(), spec.origin)
    lines: set[int] = set()

    def visit(nodes) -> None:
        for node in nodes:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                lines.add(node.lineno)
            elif isinstance(node, ast.If):
                test = ast.unparse(node.test)
                if "TYPE_CHECKING" not in test:
                    visit(node.body)
                visit(node.orelse)
            elif isinstance(node, ast.Try):
                visit(node.body)
                for h in node.handlers:
                    visit(h.body)
                visit(node.orelse)
                visit(node.finalbody)
            elif isinstance(node, (ast.With, ast.ClassDef)):
                visit(node.body)
    visit(tree.body)
    return frozenset(lines)


class ModuleLevelForbiddenContract(Contract):
    """Importing `source_modules` (and their submodules) must not load `forbidden_modules`."""

    type_name = "module_level_forbidden"
    source_modules = fields.SetField(subfield=fields.ModuleField())
    forbidden_modules = fields.SetField(subfield=fields.ModuleField())

    def check(self, graph, verbose: bool) -> ContractCheck:
        forbidden = {m.name for m in self.forbidden_modules}

        def is_forbidden(name: str) -> bool:
            return any(name == f or name.startswith(f + ".") for f in forbidden)

        def module_level_imports(importer: str) -> set[str]:
            lines = module_level_lines(importer)
            out = set()
            for imported in graph.find_modules_directly_imported_by(importer):
                details = graph.get_import_details(importer=importer, imported=imported)
                if any(d["line_number"] in lines for d in details):
                    out.add(imported)
            return out

        sources: set[str] = set()
        for m in self.source_modules:
            sources |= {m.name} | graph.find_descendants(m.name)
        chains: list[list[str]] = []
        for source in sorted(sources):
            seen, stack = {source}, [[source]]
            while stack:
                path = stack.pop()
                for imported in sorted(module_level_imports(path[-1])):
                    if is_forbidden(imported):
                        chains.append(path + [imported])
                    elif imported not in seen and imported in graph.modules \
                            and not graph.is_module_squashed(imported):
                        seen.add(imported)
                        stack.append(path + [imported])
        return ContractCheck(kept=not chains, metadata={"chains": chains})

    def render_broken_contract(self, check: ContractCheck) -> None:
        for chain in check.metadata["chains"]:
            output.print_error(" -> ".join(chain) + "  (at module level)")
            output.new_line()
