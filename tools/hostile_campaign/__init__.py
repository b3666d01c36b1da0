"""The hostile-input campaign: every public entry point fed what an adversarial user would.

Each case calls one public function (or the command line) with one hostile argument and
says what must happen:

- ``"error"``: a ``ValueError`` (``NumericalError`` included) whose message names the
  argument;
- ``"valid"``: a result, every number in it finite;
- ``"either"``: one of the two (a huge but finite input: the answer, or a
  ``NumericalError`` when it overflows).

The outcome of a case is one of :data:`runner.OUTCOMES`: ``clear`` (the error expected, naming
the argument), ``valid`` (a finite result where one may come), ``unclear`` (any other
exception, a ``ValueError`` that does not name the argument, a time-out), ``silent``
(a result where an error was due, or a result with NaN or inf in it) or ``crash`` (the
process died).  The cases run in a child process, so that a crash is counted and the
campaign resumes after it; the child's memory is capped so that an unchecked allocation
fails fast instead of taking the machine.

Run it from the repository: ``python -m tools.hostile_campaign`` prints the counts per
area and outcome (``--list`` shows every case that is not clear or valid; ``--area names,toml``
runs some areas only).

The package: :mod:`.cases` (the :class:`~.cases.Case` and the cases of issue 12),
:mod:`.families` (the third-round families of issue 17), :mod:`.runner` (the child process,
the classification and the table); ``tests/project/test_campaign.py`` runs it in the test suite.
"""
