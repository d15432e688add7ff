"""The one exception type for user mistakes: bad parameters, inputs, files. The CLI prints it without a traceback."""


class FuzzyQError(ValueError):
    """A user-facing error whose message says what was wrong and how to fix it."""
