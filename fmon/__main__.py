"""``python -m fmon`` runs the CLI."""

from fmon.cli import main

main()
