"""The type stubs: every public function has one, with a docstring and the runtime's
parameters; the package says it is typed."""

import ast
import inspect
from pathlib import Path

import bimanus
import bimanus.data
import bimanus.dataset
import bimanus.hand

ROOT = Path(bimanus.__file__).parent
MODULES = {
    "__init__.pyi": bimanus,
    "dataset.pyi": bimanus.dataset,
    "hand.pyi": bimanus.hand,
    "data/__init__.pyi": bimanus.data,
}


def stub_functions(path: Path) -> dict:
    """`name` or `Class.name` -> the stub's FunctionDef."""
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = node
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    out[f"{node.name}.{item.name}"] = item
    return out


def test_py_typed_and_stubs_are_installed():
    assert (ROOT / "py.typed").is_file()
    for name in MODULES:
        assert (ROOT / name).is_file(), name


def test_every_public_function_has_a_stub_with_a_docstring_and_the_same_parameters():
    checked = 0
    for name, module in MODULES.items():
        stubs = stub_functions(ROOT / name)
        for attr, value in vars(module).items():
            exported = module is bimanus and attr in ("run", "open")
            if attr.startswith("_") or (getattr(value, "__module__", None) != module.__name__ and not exported):
                continue
            members = {attr: value}
            if inspect.isclass(value):
                members = {f"{attr}.{k}": v for k, v in vars(value).items() if not k.startswith("_")}
                members = {k: getattr(v, "fget", v) for k, v in members.items() if callable(getattr(v, "fget", v))}
            for key, fn in members.items():
                assert key in stubs, f"{name}: no stub for {key}"
                stub = stubs[key]
                assert ast.get_docstring(stub), f"{name}: {key} has no docstring"
                assert inspect.getdoc(fn), f"{module.__name__}.{key} has no runtime docstring"
                a = stub.args
                params = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs]
                assert params == list(inspect.signature(fn).parameters), f"{name}: {key}: {params}"
                checked += 1
    assert checked >= 25, checked
