"""The analysis of a whole lab study: every run under a recordings root, compared across
participants (``driverloop analyze``, docs/design.md §12)."""
