"""Every public module, class and function of the package is documented (python-control style)."""

import importlib
import inspect
import pkgutil

import semiactive


def test_public_api_has_docstrings():
    missing = []
    for info in pkgutil.walk_packages(semiactive.__path__, "semiactive."):
        if info.name.endswith("__main__"):
            continue
        mod = importlib.import_module(info.name)
        if not (mod.__doc__ or "").strip():
            missing.append(info.name)
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != info.name:
                continue
            target = getattr(obj, "py_func", obj)  # numba dispatchers wrap the function
            if inspect.isclass(obj) or inspect.isfunction(target):
                if not (target.__doc__ or "").strip():
                    missing.append(f"{info.name}.{name}")
    assert not missing, f"undocumented: {missing}"
