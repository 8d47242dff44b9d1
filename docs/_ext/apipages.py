"""API reference pages generated from ``__all__`` (a small Sphinx extension).

The public API is everything listed in ``__all__`` of ``semiactive`` and of each of its
public modules and subpackages (found by walking the package, so a subpackage added by a
later branch appears without editing the docs).  Every such *namespace* gets one page
listing its names; every distinct object gets exactly one page of its own, at its
*canonical* name: the shallowest subpackage that exports it (``semiactive.models.QuarterCar``
rather than ``semiactive.QuarterCar`` or ``semiactive.models.vehicle.QuarterCar``).  Other
namespaces that export the same object link to that page.  Documenting each object once keeps
cross-references unambiguous.

Checked at build time (warnings, so ``sphinx-build -W`` fails):

* a name in ``__all__`` that the namespace does not define;
* a public module or subpackage that cannot be imported;
* a canonical name that autodoc did not document (import error, missing docstring page).

:func:`collect_api` needs no Sphinx and is what ``tests/test_docs.py`` checks.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import pprint
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PACKAGE = "semiactive"
API_DIR = "api"
GENERATED = "generated"  # object pages: docs/api/generated/<canonical>.rst


@dataclass
class Entry:
    """One object of the public API."""

    name: str  # attribute name
    kind: str  # "class", "function" or "data"
    canonical: str  # full dotted name of its page
    obj: Any = field(repr=False)


@dataclass
class Namespace:
    """A public module or package with ``__all__``."""

    module: str
    is_package: bool
    names: list[str]
    doc: str


@dataclass
class Api:
    """The public API: namespaces, canonical entries and problems found."""

    namespaces: list[Namespace]
    entries: dict[tuple[str, str], Entry]  # (namespace, name) -> entry
    problems: list[str]

    def canonical_names(self) -> list[str]:
        """Every canonical full name, sorted (one page each)."""
        return sorted({e.canonical for e in self.entries.values()})


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "class"
    target = getattr(obj, "py_func", obj)  # numba dispatchers wrap the Python function
    if inspect.isfunction(target) or inspect.isbuiltin(target) or inspect.ismethod(target):
        return "function"
    return "data"


def public_modules(package: str = PACKAGE) -> tuple[list[str], list[str]]:
    """Names of the package and its public submodules (no ``_private`` part, no ``__main__``).

    Returns
    -------
    modules : list of str
        Importable module names, the package first.
    problems : list of str
        Modules that failed to import, with the error.
    """
    root = importlib.import_module(package)
    names = [package]
    problems: list[str] = []

    def onerror(name: str) -> None:
        problems.append(f"{name}: cannot be imported while walking the package")

    for info in pkgutil.walk_packages(root.__path__, package + ".", onerror=onerror):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts[1:]):
            continue
        names.append(info.name)
    ok = []
    for name in names:
        try:
            importlib.import_module(name)
        except Exception as exc:  # noqa: BLE001 - reported as a build warning
            hint = ""
            if isinstance(exc, ModuleNotFoundError) and not str(exc.name).startswith(package):
                hint = f"; install the extra of {package} that provides {exc.name!r}"
            problems.append(f"{name}: import failed ({type(exc).__name__}: {exc}){hint}")
            continue
        ok.append(name)
    return ok, problems


def collect_api(package: str = PACKAGE) -> Api:
    """Collect every public name and choose its canonical page (see the module docstring)."""
    modules, problems = public_modules(package)
    namespaces: list[Namespace] = []
    for name in modules:
        mod = importlib.import_module(name)
        if not hasattr(mod, "__all__"):
            continue
        names = [str(n) for n in mod.__all__]
        missing = [n for n in names if not hasattr(mod, n)]
        for n in missing:
            problems.append(f"{name}.__all__ lists {n!r}, which the module does not define")
        names = [n for n in names if hasattr(mod, n)]
        namespaces.append(
            Namespace(name, hasattr(mod, "__path__"), names, inspect.getdoc(mod) or "")
        )

    def rank(ns: Namespace) -> tuple[int, int]:
        # Prefer subpackages over modules, the shallowest first; the top-level package only
        # where nothing else exports the object.
        depth = ns.module.count(".")
        top = ns.module == package
        return (1 if top else 0, 0 if ns.is_package else 1, depth)

    owners: dict[tuple[str, int], list[Namespace]] = {}
    for ns in namespaces:
        mod = importlib.import_module(ns.module)
        for n in ns.names:
            owners.setdefault((n, id(getattr(mod, n))), []).append(ns)
    entries: dict[tuple[str, str], Entry] = {}
    for (n, _), nss in owners.items():
        best = min(nss, key=rank)
        obj = getattr(importlib.import_module(best.module), n)
        canonical = f"{best.module}.{n}"
        for ns in nss:
            entries[(ns.module, n)] = Entry(n, _kind(obj), canonical, obj)
    return Api(namespaces, entries, problems)


# --------------------------------------------------------------------------------------
# page writing


def _title(text: str, ch: str = "=") -> str:
    return f"{text}\n{ch * len(text)}\n"


def _summary(entry: Entry, attr_docs: dict[str, str]) -> str:
    if entry.kind == "data":
        doc = attr_docs.get(entry.canonical, "")
    else:
        doc = inspect.getdoc(getattr(entry.obj, "py_func", entry.obj)) or ""
    first = doc.strip().split("\n\n")[0].replace("\n", " ").strip()
    # A summary cell must be one line of inline markup; drop literal-block markers.
    return first.rstrip(":") if first.endswith("::") else first


def data_docs(api: Api) -> dict[str, str]:
    """Attribute docstrings (``#:`` comments or a string after the assignment) of data entries.

    Looked up in every public module, since a constant is often defined in a submodule and
    re-exported by its package.
    """
    from sphinx.pycode import ModuleAnalyzer

    found: dict[str, str] = {}
    modules, _ = public_modules()
    analyzers = {}
    for m in modules:
        try:
            analyzers[m] = ModuleAnalyzer.for_module(m).find_attr_docs()
        except Exception:  # noqa: BLE001 - no source: no attribute docs
            analyzers[m] = {}
    for e in api.entries.values():
        if e.name == "__version__":
            found[e.canonical] = "Version of the installed package (PEP 440 string)."
        if e.kind != "data" or e.canonical in found:
            continue
        for m, docs in analyzers.items():
            mod = importlib.import_module(m)
            if getattr(mod, e.name, None) is e.obj and ("", e.name) in docs:
                found[e.canonical] = "\n".join(docs[("", e.name)]).strip()
                break
    return found


def _value(obj: Any, limit: int = 900) -> str:
    text = pprint.pformat(obj, width=88, compact=True, sort_dicts=False)
    if len(text) > limit:
        text = text[:limit].rstrip() + " ..."
    return text


def _object_page(entry: Entry, attr_docs: dict[str, str]) -> str:
    mod, _, name = entry.canonical.rpartition(".")
    out = [_title(name), f".. currentmodule:: {mod}\n"]
    if entry.kind == "class":
        out.append(f".. autoclass:: {name}\n   :members:\n   :show-inheritance:\n")
    elif entry.kind == "function":
        out.append(f".. autofunction:: {name}\n")
    else:
        out.append(f".. py:data:: {name}\n   :type: {type(entry.obj).__name__}\n")
        doc = attr_docs.get(entry.canonical, "")
        if doc:
            out.append("\n".join("   " + ln if ln else "" for ln in doc.splitlines()) + "\n")
        out.append("   Value:\n\n   .. code-block:: text\n")
        out.append("\n".join("      " + ln for ln in _value(entry.obj).splitlines()) + "\n")
    return "\n".join(out)


def _rst_cell(text: str) -> str:
    return text.replace("|", "\\|") or " "


def _namespace_page(ns: Namespace, api: Api, attr_docs: dict[str, str]) -> str:
    kind = "package" if ns.is_package else "module"
    out = [_title(f"{ns.module}")]
    # A package may re-export a function under its module's name (``identification.validate``
    # is both): the object keeps the name, the module page is then not indexed.
    clash = ns.module in {e.canonical for e in api.entries.values()}
    if ns.doc:
        opts = "\n   :no-index:" if clash else ""
        out.append(f".. automodule:: {ns.module}\n   :no-members:{opts}\n")
    elif not clash:
        out.append(f".. py:module:: {ns.module}\n")
    if clash:
        out.append(f".. currentmodule:: {ns.module.rpartition('.')[0]}\n")
    out.append(f"Public {kind} ``{ns.module}``; its ``__all__`` lists {len(ns.names)} names.\n")
    rows = []
    own = []
    for n in sorted(ns.names, key=lambda s: (s.startswith("_"), s.lower())):
        e = api.entries[(ns.module, n)]
        link = f":py:obj:`{n} <{e.canonical}>`"
        where = "" if e.canonical == f"{ns.module}.{n}" else f" (documented as ``{e.canonical}``)"
        rows.append((link, e.kind, _summary(e, attr_docs) + where))
        if e.canonical == f"{ns.module}.{n}":
            own.append(e.canonical)
    out.append(".. list-table::\n   :header-rows: 1\n   :widths: 25 10 65\n")
    out.append("   * - name\n     - kind\n     - summary")
    for link, kind_, summ in rows:
        out.append(f"   * - {link}\n     - {kind_}\n     - {_rst_cell(summ)}")
    out.append("")
    if own:
        out.append(".. toctree::\n   :hidden:\n")
        out.extend(f"   {GENERATED}/{c}" for c in own)
        out.append("")
    return "\n".join(out)


def write_pages(srcdir: Path, api: Api | None = None) -> list[Path]:
    """Write ``api/<namespace>.rst`` and ``api/generated/<canonical>.rst``; return the paths.

    Files whose content is unchanged are not rewritten, so incremental builds stay quick.
    """
    api = api or collect_api()
    attr_docs = data_docs(api)
    base = Path(srcdir) / API_DIR
    gen = base / GENERATED
    gen.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def put(path: Path, text: str) -> None:
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        written.append(path)

    seen = set()
    for e in api.entries.values():
        if e.canonical in seen:
            continue
        seen.add(e.canonical)
        put(gen / f"{e.canonical}.rst", _object_page(e, attr_docs))
    for ns in api.namespaces:
        put(base / f"{ns.module}.rst", _namespace_page(ns, api, attr_docs))
    keep = set(written)
    for stale in list(gen.glob("*.rst")) + list(base.glob(f"{PACKAGE}*.rst")):
        if stale not in keep:
            stale.unlink()
    return written


# --------------------------------------------------------------------------------------
# Sphinx hooks


def _builder_inited(app: Any) -> None:
    from sphinx.util import logging

    log = logging.getLogger(__name__)
    api = collect_api()
    for p in api.problems:
        log.warning("API reference: %s", p)
    write_pages(Path(app.srcdir), api)
    app.env.semiactive_api = api.canonical_names()
    app.env.semiactive_aliases = alias_map(api)


def _check_documented(app: Any, env: Any) -> None:
    from sphinx.util import logging

    log = logging.getLogger(__name__)
    names = getattr(env, "semiactive_api", None) or collect_api().canonical_names()
    objects = env.get_domain("py").objects
    missing = [n for n in names if n not in objects]
    for n in missing:
        log.warning("API reference: public name %s has no documented page", n)


def alias_map(api: Api) -> dict[str, str]:
    """Every public spelling of an object -> its canonical name.

    Full names in every exporting namespace (``semiactive.SimulationConfig``) and, where a
    name is unique in the API, the bare name (``fis_eval``), so that references written in
    docstrings and pages resolve to the one page of the object.
    """
    out: dict[str, str] = {}
    by_name: dict[str, set[str]] = {}
    for (ns, name), e in api.entries.items():
        out[f"{ns}.{name}"] = e.canonical
        by_name.setdefault(name, set()).add(e.canonical)
    for name, canon in by_name.items():
        if len(canon) == 1 and name not in out:
            out[name] = next(iter(canon))
    return out


def _missing_reference(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve a Python reference written with an alias of a documented object."""
    if node.get("refdomain") != "py":
        return None
    from sphinx.util.nodes import make_refnode

    aliases = getattr(env, "semiactive_aliases", None)
    if aliases is None:
        aliases = env.semiactive_aliases = alias_map(collect_api())
    target = node.get("reftarget", "")
    parts = target.split(".")
    # Longest aliased prefix: ``semiactive.SimulationResult.save`` -> canonical class + ".save".
    for i in range(len(parts), 0, -1):
        head = ".".join(parts[:i])
        if head in aliases:
            new = ".".join([aliases[head], *parts[i:]])
            obj = env.get_domain("py").objects.get(new)
            if obj is not None:
                return make_refnode(app.builder, node["refdoc"], obj.docname, obj.node_id,
                                    contnode, new)  # fmt: skip
            return None
    return None


def setup(app: Any) -> dict[str, Any]:
    """Register the hooks (Sphinx extension entry point)."""
    app.connect("builder-inited", _builder_inited, priority=400)
    app.connect("env-check-consistency", _check_documented)
    app.connect("missing-reference", _missing_reference)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
