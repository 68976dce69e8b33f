"""Sub-commands of robodoc-emu, one module each (see harness.cli.COMMANDS)."""
