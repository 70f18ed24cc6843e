"""The command line: one module per subcommand; translates library errors into one line."""

__all__: list[str] = []
