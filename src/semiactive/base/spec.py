"""Parser for the ``name:key=value,key=value`` specification strings of the CLI.

Roads (``sine:amplitude=0.04,frequency=2``) and controllers (``constant:voltage=1``)
share this syntax.  ``file:PATH[,key=value]`` keeps the path verbatim.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from semiactive.base.errors import SpecError


@dataclass(frozen=True)
class Spec:
    """A parsed specification: a name and its options (values kept as strings)."""

    name: str
    options: dict[str, str] = field(default_factory=dict)
    text: str = ""

    def float(self, key: str, default: float | None = None) -> float:
        """Return option ``key`` as a float, or ``default`` when absent.

        Raises
        ------
        SpecError
            If the option is missing without default or is not a number.
        """
        if key not in self.options:
            if default is None:
                raise SpecError(f"{self.text!r}: missing option '{key}=' for '{self.name}'")
            return float(default)
        raw = self.options[key]
        try:
            return float(raw)
        except ValueError:
            raise SpecError(
                f"{self.text!r}: option '{key}' must be a number, got {raw!r}"
            ) from None

    def str(self, key: str, default: str | None = None) -> str:
        """Return option ``key`` as a string, or ``default`` when absent."""
        if key not in self.options:
            if default is None:
                raise SpecError(f"{self.text!r}: missing option '{key}=' for '{self.name}'")
            return default
        return self.options[key]

    def bool(self, key: str, default: bool = False) -> bool:
        """Return option ``key`` as a bool (true/false/1/0/yes/no)."""
        if key not in self.options:
            return default
        raw = self.options[key].strip().lower()
        if raw in ("1", "true", "yes", "on"):
            return True
        if raw in ("0", "false", "no", "off"):
            return False
        raise SpecError(f"{self.text!r}: option '{key}' must be true or false, got {raw!r}")

    def check_keys(self, allowed: set[str] | frozenset[str]) -> None:
        """Raise :class:`SpecError` naming any option not in ``allowed``."""
        unknown = sorted(set(self.options) - set(allowed))
        if unknown:
            raise SpecError(
                f"{self.text!r}: unknown option(s) {', '.join(unknown)} for '{self.name}'; "
                f"valid: {', '.join(sorted(allowed)) or '(none)'}"
            )


def parse_spec(text: str) -> Spec:
    """Parse ``name[:key=value,...]``.

    ``file:PATH[,key=value...]`` takes the first comma-free token after the colon as the
    path (option ``path``).

    Raises
    ------
    SpecError
        If the string is empty or an option lacks ``=``.
    """
    if not isinstance(text, str) or not text.strip():
        raise SpecError(f"empty specification {text!r}; expected name[:key=value,...]")
    text = text.strip()
    name, _, rest = text.partition(":")
    name = name.strip().lower()
    if not name:
        raise SpecError(f"{text!r}: missing name before ':'")
    options: dict[str, str] = {}
    items = [s for s in rest.split(",")] if rest else []
    if name == "file" and items:
        options["path"] = items.pop(0).strip()
    for item in items:
        item = item.strip()
        if not item:
            continue
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise SpecError(f"{text!r}: option {item!r} must have the form key=value")
        key = key.strip().lower()
        if key in options:
            raise SpecError(f"{text!r}: option '{key}' given twice")
        options[key] = value.strip()
    return Spec(name=name, options=options, text=text)
