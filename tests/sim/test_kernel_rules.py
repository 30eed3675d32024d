"""What the kernels the compiled loops reach may do, read from their source.

The continuous loop, the sampled loop and the digital period are compiled without
Numba's reference counts (arsmc/sim/compiled.py, "Reference counts"). A kernel they
call may then be compiled in that mode too (whichever caller compiles it first), so
it must neither allocate an array (Numba refuses to compile it there, but only when
the loop compiles it first: with a warm cache the mistake would reach a user's first
run) nor return one of its array arguments or a view of one (its callers would
release a count they never took). These tests read every Numba function of the
modules the loops reach and name what breaks either rule.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import textwrap

from arsmc.sim import compiled

MODULES = (
    *compiled._INLINED,
    "arsmc.sim.compiled",
    "arsmc.sim.sampled_loop",
    "arsmc.sim.period",
    "arsmc.control.sensors",
)
"""The modules whose Numba functions the loops inline or call (the sampled loop's list
of them is compiled._INLINED and these)."""

ALLOCATING = {
    "empty",
    "zeros",
    "ones",
    "full",
    "array",
    "asarray",
    "ascontiguousarray",
    "empty_like",
    "zeros_like",
    "ones_like",
    "full_like",
    "copy",
    "concatenate",
    "stack",
    "hstack",
    "vstack",
    "dot",
    "outer",
    "arange",
    "linspace",
}
"""numpy's functions that make a new array. Its ufuncs (np.sqrt, np.abs) and array
arithmetic (a + b) allocate only on arrays, which a reading of the source cannot tell
from scalars: those Numba's own refusal catches, when the loop compiles first."""


def _is_numba_function(node: ast.FunctionDef) -> bool:
    for decorator in node.decorator_list:
        target = decorator.func if isinstance(decorator, ast.Call) else decorator
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in ("njit", "jit"):
            return True
    return False


def _views_of(value: ast.AST, arrays: set[str]) -> bool:
    """``value`` is an argument, a slice of one, or a tuple holding either."""
    if isinstance(value, ast.Name):
        return value.id in arrays
    if isinstance(value, ast.Subscript):
        sliced = any(isinstance(n, ast.Slice) for n in ast.walk(value.slice))
        return sliced and _views_of(value.value, arrays)
    if isinstance(value, ast.Tuple):
        return any(_views_of(element, arrays) for element in value.elts)
    return False


def breaches(source: str, where: str) -> list[str]:
    """Each allocation or returned array view in the Numba functions of ``source``, in
    the order of their lines."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.FunctionDef) or not _is_numba_function(node):
            continue
        arguments = {a.arg for a in node.args.args}
        for inner in ast.walk(node):
            if isinstance(inner, ast.Call) and isinstance(inner.func, ast.Attribute):
                owner = getattr(inner.func.value, "id", "")
                if owner in ("np", "numpy") and inner.func.attr in ALLOCATING:
                    found.append((inner.lineno, f"{node.name} calls np.{inner.func.attr}"))
                elif inner.func.attr == "copy" and not inner.args:
                    found.append((inner.lineno, f"{node.name} copies an array"))
            returned = inner.value if isinstance(inner, ast.Return) else None
            if returned is not None and _views_of(returned, arguments):
                found.append((inner.lineno, f"{node.name} returns an array it was given"))
    return [f"{where}:{line}: {what}" for line, what in sorted(found)]


def test_no_kernel_the_loops_reach_allocates_or_returns_an_array_it_was_given():
    found = []
    for name in MODULES:
        module = importlib.import_module(name)
        found += breaches(inspect.getsource(module), name)
    assert not found, "\n".join(found)


def test_the_reading_names_an_allocation_and_a_returned_view():
    planted = textwrap.dedent(
        """
        @numba.njit(cache=True)
        def law(Y, w):
            scratch = np.empty(3)
            return w[:, 1:], 2

        @numba.njit
        def fine(a, b):
            a[:] = 0.0
            n = a.shape[0]
            return n > 1
        """
    )
    assert breaches(planted, "planted") == [
        "planted:4: law calls np.empty",
        "planted:5: law returns an array it was given",
    ]
