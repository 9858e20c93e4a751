"""The ``qdframe`` command's subcommands, a module each, its arguments beside its handler.

A command module holds ``NAME`` (the subcommand), ``HELP`` (its line in
``qdframe --help``), ``add_arguments(parser)``, which declares its arguments on its
own subparser, and ``handle(arguments) -> int``, which does the work and returns
the exit status. `qdframe.app.cli` builds the root parser from the modules and
does for every command what they share: it joins the processes of a run over
several hosts and applies ``--compile-cache`` before the handler, and prints the
errors of `qdframe.app.errors` in one line (exit status 2). Option groups that
several commands take are declared once, in `qdframe.app.commands.options`.
"""
