"""The one kind of error that is the user's, not a bug: bad input (a parameter, a file, a bag, an option).

Everything that raises it says what is wrong in one line; the command line prints that line and exits 2.
Any other exception is a bug: it propagates with its traceback (exit 1).
"""


class BadInput(ValueError):
    """Input that cannot be used; str() is one line naming the problem."""
