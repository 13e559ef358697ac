"""Small subcommands of the ``ross`` command."""
