"""One module per ``luces`` subcommand (see renderer/cli.py)."""
