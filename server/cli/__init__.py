"""The `seek` command line (typer); one module per command group."""
