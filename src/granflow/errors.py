"""Exceptions that mean "the input is wrong": the CLI prints their one-line message and exits 2."""


class InputError(ValueError):
    """Bad input: names the field, the value given and what is allowed."""


class RunAborted(RuntimeError):
    """A run stopped on a non-finite or unphysical state; the last good state was saved."""
