"""The exception types of sac: ``SacError``, the one that reaches users, and ``DeviceError``,
what a device port raises.

A ``SacError`` carries a single line that names what was wrong and what was expected; the
command line prints it and exits with code 2, the GUI shows it in a message. A
``DeviceError`` (a time-out, a disconnected device, a wrong frame) never reaches a user as
such: the sequencer retries the step or pauses with a message, the lab turns it into a
``SacError``. Anything else escaping is a bug.
"""


class SacError(Exception):
    """A user-facing error with a one-line message."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


class DeviceError(Exception):
    """A device failed (time-out, disconnected, wrong frame). Carries a one-line message."""
