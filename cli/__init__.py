"""shadeline's command line: a thin click group, one module per command."""
