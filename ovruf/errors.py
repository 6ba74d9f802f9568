"""Errors a user can act on.

Anything raised as a UserError reaches the terminal as one short line and exit code 2, never as a
traceback: the message must name the file and the field (or flag) that is wrong.
"""


class UserError(Exception):
    """Bad input from the user: a file, a flag or a parameter. The CLI prints it and exits 2."""
