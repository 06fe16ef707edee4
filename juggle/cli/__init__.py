"""The ``juggle`` command line."""
