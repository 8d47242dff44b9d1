"""Studies: the paper's study (definition, runner, tables, figures, report) and its tuning."""
