"""Sub-commands of the ``granular-dating`` CLI: each module has ``add_parser`` and ``run``."""
