"""Command-line interface (``flutter``): click group in :mod:`.main`, one module per subcommand."""
