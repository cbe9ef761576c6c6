"""The small exception hierarchy every sonify module raises.

A leaf module (imports nothing of ours), so the contracts can use it too. The command line turns
any :class:`SonifyError` into one line on stderr and exit status 2: these are errors a *user* can
cause (a bad file, a bad value, a missing device). Anything else is a bug and keeps its traceback.
"""


class SonifyError(Exception):
    """Base of all user-facing errors: the message is one complete line."""


class InputError(SonifyError, ValueError):
    """An input file is missing, unreadable or malformed (names the file and what is wrong)."""


class ParameterError(SonifyError, ValueError):
    """A parameter (preset key, --set value, function argument) is outside what is allowed."""


class DeviceError(SonifyError, RuntimeError):
    """An audio/MIDI/camera device or an optional system library is missing or failed."""


class PluginError(SonifyError, RuntimeError):
    """An encoder plug-in broke its contract (raised, returned something that is not valid Cues,
    changed its input grid, or took longer than the per-frame budget); the message names its
    distribution and version and what it broke (sonify.guard)."""


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the choice closest to a misspelt ``word``, case aside (difflib's
    ratio at least 0.6, its default), else ``""``: appended to an error line naming an unknown name."""
    import difflib

    by_lower = {str(c).lower(): str(c) for c in choices}
    close = difflib.get_close_matches(str(word).lower(), list(by_lower), n=1)
    return f" (did you mean {by_lower[close[0]]!r}?)" if close else ""
