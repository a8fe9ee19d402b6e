"""The ``lsqi-prep`` command line: one module per command group, each a short adapter.

Exit codes: 0 success, 1 findings (validate, check), 2 bad input or usage, 3 internal error.
Library errors become a one-line message on stderr, never a traceback (set
``LSQI_PREP_DEBUG=1`` to see one for an internal error).

Commands are imported when they run (or when their ``--help`` is asked for): ``lsqi-prep
--help`` and a reader command do not pay for importing scipy or h5py.  The table below is the
only list of commands; each entry names its module, the click command in it, and the one-line
help shown in ``lsqi-prep --help``.
"""

from __future__ import annotations

import importlib

import click

from .. import __version__

#: ``name: (module, attribute, short help)``, in the order ``--help`` lists them.
COMMANDS = {
    "inspect": ("files", "inspect", "Summarize a file: modes, frequencies, masses, points."),
    "convert": ("files", "convert", "Write any readable mode set as lsqi-prep CSV."),
    "build": ("tables", "build", "Build the HDF5 lookup table from a YAML manifest."),
    "validate": ("tables", "validate", "Check a table: schema, checksums, factor identities."),
    "pick": ("pick", "pick", "Choose and explain the fit gridpoints of a manifest."),
    "check": ("check", "check", "Check mode-set files, tables and model sets (the CI gate)."),
    "transition": ("transition", "transition", "Carry an elastic state from one model to another."),
    "samples": ("samples", "samples", "Regenerate the sample model set, or write a dispersed one."),
}


class _Commands(click.Group):
    """A group that imports a command's module only when that command is used."""

    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        module, attr, _ = COMMANDS[name]
        return getattr(importlib.import_module(f"{__name__}.{module}"), attr)

    def format_commands(self, ctx, formatter):
        rows = [(name, short) for name, (_, _, short) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="lsqi-prep")
def main():
    """Prepare FEM mode sets for energy-preserving (LSQI) elastic model transitions."""
