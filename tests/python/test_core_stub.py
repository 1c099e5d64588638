"""The type stub python/agv/_core.pyi against the live module agv._core: the same names, enum
members, attributes (read-only or not), signatures and types, both ways; and mypy's stubtest.

pybind11 functions carry their signature only in the first line of their docstring (stubtest
cannot read it), so the signatures are compared here from those lines.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

import agv
from agv import _core

STUB_PATH = Path(agv.__file__).with_name("_core.pyi")
SOURCE_ROOT = STUB_PATH.parents[1]  # python/: where mypy finds agv/_core.pyi

# How pybind11 writes a type in a docstring -> how the stub writes it.
RUNTIME_TO_STUB = {
    "typing.SupportsFloat | typing.SupportsIndex": "float",
    "typing.SupportsInt | typing.SupportsIndex": "int",
    "numpy.ndarray": "_Frame",
    "numpy.typing.NDArray[numpy.uint8]": "_Frame",
    "typing.Annotated[numpy.typing.NDArray[numpy.float64], '[3, 1]']": "npt.NDArray[np.float64]",
    "object": "_Target",  # the arm's targets: any 3 real numbers, checked by the binding
}


@dataclass(frozen=True)
class Param:
    """One parameter of a signature: name, kind, type text, whether it has a default."""

    name: str
    kind: str  # "positional" or "keyword"
    type: str
    has_default: bool


@dataclass(frozen=True)
class Signature:
    params: tuple[Param, ...]
    returns: str


def _params(args: ast.arguments, normalise: Any) -> tuple[Param, ...]:
    """The parameters after self, with their kinds and normalised types."""
    positional = args.posonlyargs + args.args
    first_default = len(positional) - len(args.defaults)
    out = [
        Param(a.arg, "positional", normalise(a.annotation), i >= first_default)
        for i, a in enumerate(positional)
    ]
    out += [
        Param(a.arg, "keyword", normalise(a.annotation), d is not None)
        for a, d in zip(args.kwonlyargs, args.kw_defaults, strict=True)
    ]
    if out and out[0].name in ("self", "arg0") and out[0].type in ("", "__self__"):
        out = out[1:]
    return tuple(out)


def _runtime_type(node: ast.expr | None, owner: str = "") -> str:
    if node is None:
        return ""
    text = ast.unparse(node).replace("agv._core.", "")
    if owner and text == owner:
        return "__self__"
    return RUNTIME_TO_STUB.get(text, text)


def _stub_type(node: ast.expr | None) -> str:
    return "" if node is None else ast.unparse(node)


def runtime_signature(obj: Any, owner: str = "") -> Signature:
    """The signature pybind11 wrote on the first line of obj's docstring."""
    line = (obj.__doc__ or "").splitlines()[0]
    line = re.sub(r"<[^<>]*>", "...", line)  # defaults shown as <agv._core.X object at 0x...>
    func = ast.parse(f"def f{line[line.index('(') :]}: ...").body[0]
    assert isinstance(func, ast.FunctionDef)

    def normalise(node: ast.expr | None) -> str:
        return _runtime_type(node, owner)

    return Signature(_params(func.args, normalise), normalise(func.returns))


def stub_signature(func: ast.FunctionDef) -> Signature:
    """The signature the stub declares (self has no annotation there)."""
    params = _params(func.args, _stub_type)
    if params and params[0].name == "self":
        params = params[1:]
    return Signature(params, _stub_type(func.returns))


def _stub() -> ast.Module:
    return ast.parse(STUB_PATH.read_text(encoding="utf-8"))


def stub_top_level() -> dict[str, ast.stmt]:
    """The stub's public top-level names and their nodes."""
    out: dict[str, ast.stmt] = {}
    for node in _stub().body:
        if isinstance(node, ast.ClassDef | ast.FunctionDef):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
    return {k: v for k, v in out.items() if not k.startswith("_")}


def runtime_public(obj: Any) -> set[str]:
    return {n for n in dir(obj) if not n.startswith("_")}


def _is_enum(cls: type) -> bool:
    return hasattr(cls, "__members__")


@dataclass
class StubMember:
    """A class member of the stub: an attribute, a property or a method."""

    node: ast.stmt
    writable: bool = True


def stub_members(cls_node: ast.ClassDef) -> dict[str, StubMember]:
    """Public attributes (writable), properties (writable with a setter) and methods."""
    out: dict[str, StubMember] = {}
    for node in cls_node.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = StubMember(node)
        elif isinstance(node, ast.FunctionDef):
            decorators = [ast.unparse(d) for d in node.decorator_list]
            if "property" in decorators:
                out[node.name] = StubMember(node, writable=False)
            elif f"{node.name}.setter" in decorators:
                out[node.name].writable = True
            else:
                out[node.name] = StubMember(node)
    return {k: v for k, v in out.items() if not k.startswith("_") or k == "__init__"}


def enum_members(cls_node: ast.ClassDef) -> list[str]:
    """The stub's enum members: the ClassVar annotations of the class's own type."""
    own = f"ClassVar[{cls_node.name}]"
    return [
        node.target.id
        for node in cls_node.body
        if isinstance(node, ast.AnnAssign)
        and isinstance(node.target, ast.Name)
        and ast.unparse(node.annotation) == own
    ]


# ---------------------------------------------------------------- the tests

STUB_CLASSES = {n: v for n, v in stub_top_level().items() if isinstance(v, ast.ClassDef)}
RUNTIME_CLASSES = sorted(n for n in runtime_public(_core) if isinstance(getattr(_core, n), type))
RUNTIME_FUNCTIONS = sorted(n for n in runtime_public(_core) if n not in RUNTIME_CLASSES)


def test_the_stub_and_the_module_have_the_same_names() -> None:
    stub = stub_top_level()
    assert set(stub) == runtime_public(_core)
    assert "__version__" in {
        n.target.id
        for n in _stub().body
        if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
    }
    assert isinstance(_core.__version__, str)


@pytest.mark.parametrize("name", [n for n in RUNTIME_CLASSES if _is_enum(getattr(_core, n))])
def test_enum_members_are_equal(name: str) -> None:
    node = STUB_CLASSES[name]
    assert [ast.unparse(b) for b in node.bases] == ["_Enum"]
    assert enum_members(node) == list(getattr(_core, name).__members__)


@pytest.mark.parametrize("name", [n for n in RUNTIME_CLASSES if not _is_enum(getattr(_core, n))])
def test_class_members_match(name: str) -> None:
    cls = getattr(_core, name)
    members = stub_members(STUB_CLASSES[name])
    assert set(members) - {"__init__"} == runtime_public(cls)
    has_init = (cls.__init__.__doc__ or "").startswith("__init__(")
    assert ("__init__" in members) == has_init, "a stub __init__ exactly where pybind11 has one"
    for member, stub in members.items():
        runtime = getattr(cls, member)
        if isinstance(runtime, property):
            assert stub.writable == (runtime.fset is not None), f"{name}.{member} writable"
            wanted = runtime_signature(runtime.fget, name).returns
            node = stub.node
            if isinstance(node, ast.AnnAssign):
                declared = _stub_type(node.annotation)
            else:
                assert isinstance(node, ast.FunctionDef)
                declared = stub_signature(node).returns
            assert declared == wanted, f"{name}.{member}"
        else:
            assert isinstance(stub.node, ast.FunctionDef), f"{name}.{member} is a method"
            assert stub_signature(stub.node) == runtime_signature(runtime, name), member


@pytest.mark.parametrize("name", RUNTIME_FUNCTIONS)
def test_function_signatures_match(name: str) -> None:
    node = stub_top_level()[name]
    assert isinstance(node, ast.FunctionDef)
    assert stub_signature(node) == runtime_signature(getattr(_core, name))


def test_a_changed_signature_is_caught() -> None:
    """The comparison itself: an int where the core takes a float."""
    source = STUB_PATH.read_text(encoding="utf-8")
    tree = ast.parse(source.replace("min_coverage: float = ...", "min_coverage: int = ..."))
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    init = stub_members(classes["LineParams"])["__init__"].node
    assert isinstance(init, ast.FunctionDef)
    assert stub_signature(init) != runtime_signature(_core.LineParams.__init__, "LineParams")


@pytest.mark.slow
def test_stubtest_finds_nothing(tmp_path: Path) -> None:
    """mypy's stubtest (names and attributes; it cannot see pybind11 signatures)."""
    allowlist = tmp_path / "allowlist.txt"
    allowlist.write_text(
        # every pybind11 class has the metaclass pybind11_type, which a stub cannot name
        "agv\\._core\\.[A-Z]\\w*\n"
        # results made only by the core: no constructor from Python
        "agv\\._core\\.(IkResult|PidOutput)\\.__init__\n"
    )
    env = {**os.environ, "MYPYPATH": str(SOURCE_ROOT)}
    run = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "agv._core", "--concise"]
        + ["--allowlist", str(allowlist)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert run.returncode == 0, run.stdout + run.stderr
