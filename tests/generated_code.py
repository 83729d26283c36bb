"""A check of generated kernels: no local is assigned twice on one path of one region.

A region is a function's body or a loop's body (a loop body runs again, so it may assign
what the code before the loop assigned: the state it carries from one step to the next).
On every path through a region each local is assigned at most once; the two branches of
an ``if`` are two paths. A name assigned twice on a path holds two values there, which is
how one local comes to carry two meanings (the error component e2 overwritten by ‖e‖²).
"""

from __future__ import annotations

import ast


def reassigned_locals(source: str) -> list[str]:
    """``function: name (line)`` for each local assigned a second time on a path."""
    found: list[str] = []
    for node in ast.parse(source).body:
        if isinstance(node, ast.FunctionDef):
            arguments = {a.arg for a in node.args.args}
            _region(node.body, set(arguments), f"{node.name}", found)
    return found


def _targets(target) -> list[ast.Name]:
    if isinstance(target, ast.Name):
        return [target]
    if isinstance(target, (ast.Tuple, ast.List)):
        return [name for element in target.elts for name in _targets(element)]
    return []  # a subscript or an attribute writes into an object, not a local


def _assign(names, assigned: set, where: str, found: list) -> None:
    for name in names:
        if name.id in assigned:
            found.append(f"{where}: {name.id} (line {name.lineno})")
        assigned.add(name.id)


def _region(statements, assigned: set, where: str, found: list) -> set:
    """Walk ``statements`` with ``assigned`` the locals assigned so far on this path;
    return those assigned after them."""
    for statement in statements:
        if isinstance(statement, ast.Assign):
            for target in statement.targets:
                _assign(_targets(target), assigned, where, found)
        elif isinstance(statement, (ast.AugAssign, ast.AnnAssign)):
            _assign(_targets(statement.target), assigned, where, found)
        elif isinstance(statement, ast.If):
            body = _region(statement.body, set(assigned), where, found)
            orelse = _region(statement.orelse, set(assigned), where, found)
            assigned = body | orelse
        elif isinstance(statement, (ast.For, ast.While)):
            inner = set(_targets(statement.target)) if isinstance(statement, ast.For) else set()
            loop = _region(statement.body, {n.id for n in inner}, where, found)
            _region(statement.orelse, set(assigned), where, found)
            assigned = assigned | loop
        elif isinstance(statement, (ast.FunctionDef, ast.With, ast.Try)):
            raise ValueError(f"{where}: unexpected {type(statement).__name__} in generated code")
    return assigned
