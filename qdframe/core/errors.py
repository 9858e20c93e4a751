"""`UserError`: what a caller can fix from its message alone, whichever floor raised it.

Each floor raises its own error for what it cannot do as given (a config that
cannot be read, a run that cannot start, a directory without finished runs),
deriving from the built-in error it is and from `UserError`, so that the
``qdframe`` command prints every one of them in one line with exit status 2.
"""


class UserError(Exception):
    """Raised for input a user can correct: the message names what is wrong and what would do."""
