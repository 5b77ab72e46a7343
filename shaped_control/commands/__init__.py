"""The design commands of ``shaped-control``: one module, or one package, per subcommand.

A command package splits by role the same way every time: ``command.py`` (arguments in,
one call, printing out), ``compute.py`` (the work; returns data), ``report.py``
(Markdown, JSON, params text) and ``figures.py`` (matplotlib only). The pieces every
command shares (options, run folders, output files, tables, the pyplot set-up) live once
in ``_shared/``. A command may use another command's computation, report or figures,
never its ``command.py``.
"""
