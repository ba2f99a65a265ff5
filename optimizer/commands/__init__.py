"""One module per ``qcar`` command: ``add_arguments(parser)`` and ``run(args)``."""
