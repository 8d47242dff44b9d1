"""JSON schema of a Mamdani fuzzy inference system, validated with pydantic v2.

A fuzzy system is plain data::

    {"inputs":  [{"name": "e", "range": [lo, hi],
                  "terms": {"Low": ["tri", [a, b, c]], "Good": ["trap", [a, b, c, d]], ...}}, ...],
     "outputs": [{"name": "kp", "range": [lo, hi], "terms": {"L": ["gauss", [mean, sigma]], ...}}],
     "rules":   [{"if": {"e": "High", "de": "High"}, "then": {"kp": "B"}}, ...],
     "and": "min", "implication": "min", "aggregation": "max",
     "defuzzification": "centroid", "resolution": 201}

Term types: ``tri`` [a, b, c] with a <= b <= c and a < c; ``trap`` [a, b, c, d] with
a <= b <= c <= d and a < d; ``gauss`` [mean, sigma] with sigma > 0.  Parameters are in the unit
of their variable and may lie outside the variable's range (shoulder terms).  A rule may omit
inputs ("don't care") and outputs, but names at least one of each.  The keys ``and``,
``implication``, ``aggregation``, ``defuzzification`` and ``resolution`` are optional and default
to the values above.

:func:`validate_fis` turns every failure (pydantic or semantic) into a one-line
:class:`semiactive.base.errors.ConfigError` whose field is the path of the offending item, e.g.
``fis.inputs[0].terms.Low: value [0.5, 0.2, 0.9] is invalid; valid: tri [a, b, c] with
a <= b <= c and a < c``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
)
from pydantic_core import PydanticCustomError

from semiactive.base.errors import ConfigError

__all__ = [
    "TERM_TYPES",
    "FisSpec",
    "RuleSpec",
    "VariableSpec",
    "validate_fis",
]

#: Number of parameters and the valid-range text of each membership function type.
TERM_TYPES: dict[str, tuple[int, str]] = {
    "tri": (3, "tri [a, b, c] with a <= b <= c and a < c"),
    "trap": (4, "trap [a, b, c, d] with a <= b <= c <= d and a < d"),
    "gauss": (2, "gauss [mean, sigma] with sigma > 0"),
}

MAX_RESOLUTION = 1_000_000

# Valid-range text per field name, used to explain pydantic's built-in errors.
_HELP: dict[str, str] = {
    "fis": "an object with keys inputs, outputs, rules[, and, implication, aggregation, "
    "defuzzification, resolution]",
    "inputs": "a non-empty list of variables {name, range, terms}",
    "outputs": "a non-empty list of variables {name, range, terms}",
    "rules": 'a non-empty list of rules {"if": {input: term}, "then": {output: term}}',
    "name": "a non-empty string",
    "range": "[lo, hi] with finite numbers lo < hi",
    "terms": "a non-empty object term name -> [type, params]",
    "if": "a non-empty object input name -> term name",
    "then": "a non-empty object output name -> term name",
    "and": "'min' or 'prod'",
    "implication": "'min' (the only implication supported)",
    "aggregation": "'max' (the only aggregation supported)",
    "defuzzification": "'centroid' (the only defuzzification supported)",
    "resolution": f"an integer in [3, {MAX_RESOLUTION}] (points on each output universe)",
}


def _fail(valid: str, value: Any) -> PydanticCustomError:
    # The message is only the "valid" text; the offending value travels in ctx so that
    # validate_fis can report the most specific part (e.g. a term's parameter list).
    return PydanticCustomError("fis_invalid", "{valid}", {"valid": valid, "value": value})


def _finite_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))


def _parse_term(v: Any) -> tuple[str, tuple[float, ...]]:
    """Validate ``[type, params]`` and return ``(type, params)`` with float params."""
    kinds = ", ".join(repr(k) for k in TERM_TYPES)
    if isinstance(v, str | bytes) or not isinstance(v, Sequence) or len(v) != 2:
        raise _fail(f"[type, params] with type one of {kinds}", v)
    kind, params = v
    if not isinstance(kind, str) or kind not in TERM_TYPES:
        raise _fail(f"term type one of {kinds}", kind)
    n, valid = TERM_TYPES[kind]
    if isinstance(params, str | bytes) or not isinstance(params, Sequence):
        raise _fail(valid, params)
    if len(params) != n or not all(_finite_number(p) for p in params):
        raise _fail(valid, list(params))
    p = tuple(float(x) for x in params)
    ok = {
        "tri": lambda: p[0] <= p[1] <= p[2] and p[0] < p[2],
        "trap": lambda: p[0] <= p[1] <= p[2] <= p[3] and p[0] < p[3],
        "gauss": lambda: p[1] > 0.0,
    }[kind]()
    if not ok:
        raise _fail(valid, list(params))
    return kind, p


def _parse_resolution(v: Any) -> int:
    # Accept numpy integers (strict pydantic ints do not) but never bools or floats.
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        if 3 <= int(v) <= MAX_RESOLUTION:
            return int(v)
    raise _fail(_HELP["resolution"], v)


FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Name = Annotated[str, Field(strict=True, min_length=1)]
Term = Annotated[tuple[str, tuple[float, ...]], BeforeValidator(_parse_term)]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=False)


class VariableSpec(_Frozen):
    """One input or output variable.

    Attributes
    ----------
    name : str
        Variable name (unique among all inputs and outputs).
    range : tuple of float
        Universe ``(lo, hi)`` [unit of the variable].
    terms : dict
        Term name -> ``(type, params)``.
    """

    name: Name
    range: tuple[FiniteFloat, FiniteFloat]
    terms: Annotated[dict[Name, Term], Field(min_length=1)]

    @field_validator("range")
    @classmethod
    def _lo_below_hi(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[0] < v[1]:
            raise _fail(_HELP["range"], list(v))
        return v


class RuleSpec(_Frozen):
    """One rule ``if`` (input -> term, ANDed) ``then`` (output -> term)."""

    if_: Annotated[dict[Name, Name], Field(alias="if", min_length=1)]
    then: Annotated[dict[Name, Name], Field(min_length=1)]


class FisSpec(_Frozen):
    """Validated fuzzy inference system (see the module docstring for the JSON form)."""

    inputs: Annotated[list[VariableSpec], Field(min_length=1)]
    outputs: Annotated[list[VariableSpec], Field(min_length=1)]
    rules: Annotated[list[RuleSpec], Field(min_length=1)]
    and_: Annotated[Literal["min", "prod"], Field(alias="and")] = "min"
    implication: Literal["min"] = "min"
    aggregation: Literal["max"] = "max"
    defuzzification: Literal["centroid"] = "centroid"
    resolution: Annotated[int, BeforeValidator(_parse_resolution)] = 201

    def to_dict(self) -> dict[str, Any]:
        """Return the complete JSON-ready dict (lists, not tuples; every key present)."""

        def var(v: VariableSpec) -> dict[str, Any]:
            return {
                "name": v.name,
                "range": list(v.range),
                "terms": {k: [t[0], list(t[1])] for k, t in v.terms.items()},
            }

        return {
            "inputs": [var(v) for v in self.inputs],
            "outputs": [var(v) for v in self.outputs],
            "rules": [{"if": dict(r.if_), "then": dict(r.then)} for r in self.rules],
            "and": self.and_,
            "implication": self.implication,
            "aggregation": self.aggregation,
            "defuzzification": self.defuzzification,
            "resolution": self.resolution,
        }


def _path(loc: Sequence[Any], root: str = "fis") -> str:
    out = root
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else f".{part}"
    return out


def _keys_at(loc: Sequence[Any]) -> str:
    """Valid keys of the object that holds the last element of ``loc``."""
    parent = tuple(loc[:-1])
    if not parent:
        model: type[BaseModel] = FisSpec
    elif len(parent) == 2 and parent[0] in ("inputs", "outputs"):
        model = VariableSpec
    elif len(parent) == 2 and parent[0] == "rules":
        model = RuleSpec
    else:
        return "none"
    return ", ".join(f.alias or n for n, f in model.model_fields.items())


def _to_config_error(err: dict[str, Any]) -> ConfigError:
    loc = tuple(p for p in err["loc"] if p != "[key]")
    path = _path(loc)
    ctx = err.get("ctx") or {}
    if err["type"] == "fis_invalid":
        return ConfigError(path, ctx.get("value", err["input"]), ctx["valid"])
    if err["type"] == "extra_forbidden":
        return ConfigError(path, err["input"], f"known keys only: {_keys_at(loc)}")
    names = [p for p in loc if isinstance(p, str) and p in _HELP]
    help_text = _HELP[names[-1]] if names else _HELP["fis"]
    if err["type"] == "missing" and loc and isinstance(loc[-1], int):
        # a too-short sequence: report the sequence, not its missing element
        return ConfigError(_path(loc[:-1]), err["input"], help_text)
    if err["type"] == "missing":
        return ConfigError(path, None, f"required key: {help_text}")
    return ConfigError(path, err["input"], help_text)


def _semantic_checks(spec: FisSpec) -> None:
    seen: dict[str, str] = {}
    for group in ("inputs", "outputs"):
        for i, v in enumerate(getattr(spec, group)):
            if v.name in seen:
                raise ConfigError(
                    f"fis.{group}[{i}].name",
                    v.name,
                    f"a name unique among inputs and outputs (already used by {seen[v.name]})",
                )
            seen[v.name] = f"fis.{group}[{i}]"
    ins = {v.name: v for v in spec.inputs}
    outs = {v.name: v for v in spec.outputs}
    for r, rule in enumerate(spec.rules):
        for key, table, kind in (("if", ins, "input"), ("then", outs, "output")):
            part = rule.if_ if key == "if" else rule.then
            for var, term in part.items():
                if var not in table:
                    names = ", ".join(repr(n) for n in table)
                    raise ConfigError(f"fis.rules[{r}].{key}", var, f"{kind} names {names}")
                if term not in table[var].terms:
                    names = ", ".join(repr(n) for n in table[var].terms)
                    raise ConfigError(
                        f"fis.rules[{r}].{key}.{var}", term, f"terms of {kind} {var!r}: {names}"
                    )


def validate_fis(data: Any) -> FisSpec:
    """Validate a fuzzy system given as a dict (parsed JSON).

    Parameters
    ----------
    data : dict
        Fuzzy system in the JSON form of the module docstring.

    Returns
    -------
    FisSpec
        The validated, frozen specification.

    Raises
    ------
    ConfigError
        On the first problem found, with the path of the offending item as field.
    """
    if not isinstance(data, dict):
        raise ConfigError("fis", type(data).__name__, _HELP["fis"])
    try:
        spec = FisSpec.model_validate(data)
    except ValidationError as exc:
        raise _to_config_error(exc.errors()[0]) from None
    _semantic_checks(spec)
    return spec
