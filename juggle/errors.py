"""The root error type of the project.

Every error that ``juggle`` raises on purpose derives from :class:`JuggleError`, so that the
command line can report it in one line (exit status 2) instead of a traceback, and callers can
catch the whole family at once. Subpackages define their own subclasses next to their code.
"""


class JuggleError(Exception):
    """Root of all errors raised deliberately by ``juggle``."""


class ModelError(JuggleError):
    """The robot model file is missing, malformed or inconsistent."""
