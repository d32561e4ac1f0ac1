"""The commands of the command line, one module each (argparse only).

Owns one module per command (:mod:`.run`, :mod:`.wiring`, :mod:`.animate`, :mod:`.sweep`,
:mod:`.build`, :mod:`.export_ssp`, :mod:`.tune`, :mod:`.paper`, :mod:`.studies`,
:mod:`.trackers`, and :mod:`.dev` with the developer's tools and :mod:`.fmi_check`), each
with a ``register(sub)`` that adds its parser and a ``cmd_*`` that turns the arguments into a
keyword call of a library function; :mod:`.options` holds the option groups they share.
:mod:`orchestrator.cli` registers them.

May import: what the CLI may (the top row and every folder), never :mod:`orchestrator.cli`;
nothing but the CLI imports it.
"""
