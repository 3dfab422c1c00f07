"""Checks shared by the CLI tests."""
from granflow.cli import main


def refused(capsys, argv, *needles):
    """``granflow argv`` exits 2 with one line on stderr, no traceback, holding every needle;
    returns the line."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    return err
