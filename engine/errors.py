"""The one exception type that reaches users.

A ``SacError`` carries a single line that names what was wrong and what was expected; the
command line prints it and exits with code 2, the GUI shows it in a message. Anything else
escaping is a bug.
"""


class SacError(Exception):
    """A user-facing error with a one-line message."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
