"""Command-line interface (typer): ``semiactive simulate | damper | road | plot | bench | reproduce | report | tune | identify | validate | fuzzy``."""
