"""Subcommands of the `hyvol` CLI, one module each."""
