"""FMU sources (ISO 2631-1 evaluator): read by the builder, not imported by the host."""
