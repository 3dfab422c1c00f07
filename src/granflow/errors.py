"""Exceptions the CLI turns into one line on stderr and an exit code (no traceback).

* ``InputError``: bad input, refused before any work: exit 2.
* ``RunAborted``: a run failed (a step that cannot converge, a time step that collapsed, a
  non-finite or unphysical state): exit 3. The last good state was saved as the run's
  checkpoint, where ``--resume`` finds it.
* ``RunInterrupted``: Ctrl-C (SIGINT) during a run: exit 130. The state reached was saved as
  the run's checkpoint.
"""


class InputError(ValueError):
    """Bad input: names the field, the value given and what is allowed."""


class _Stopped:
    """What a stopped run left: ``saved`` (the checkpoint's path, or None), and the model
    ``time`` [s] and ``iteration`` of the state saved there."""

    def __init__(self, message: str, saved=None, time: float | None = None, iteration: int | None = None):
        super().__init__(message)
        self.saved, self.time, self.iteration = saved, time, iteration

    def saved_text(self, what: str = "the last good state", flag: str = "resume") -> str:
        """'<what> (t = ..., iteration ...) is saved in '<path>': <flag> continues from t = ... s'."""
        if self.saved is None:
            return "nothing was saved (this run keeps no checkpoints)"
        return (f"{what} (t = {self.time:.6g} s, iteration {self.iteration}) is saved in {str(self.saved)!r}: "
                f"{flag} continues from t = {self.time:.6g} s")


class RunAborted(_Stopped, RuntimeError):
    """A run stopped on a failure; its last good state was saved (``saved``)."""


class RunInterrupted(_Stopped, Exception):
    """A run stopped by Ctrl-C (SIGINT); the state it reached was saved (``saved``)."""
