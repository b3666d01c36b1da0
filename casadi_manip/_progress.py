"""Progress of the long runs on stderr: the one implementation, on ``tqdm``.

Library functions are quiet by default: each long one takes ``progress=False``.  The
command line passes ``progress=True``.  The value of such an argument means:

* ``False`` or ``None``: nothing is shown (a disabled bar: every call on it is a no-op);
* ``True``: a ``tqdm`` bar on stderr, shown only when stderr is a terminal (a log or a pipe
  gets no control characters);
* a bar of :func:`progress` (a ``tqdm``): that bar is advanced and left open, so that one
  bar can follow several calls (:func:`casadi_manip.paper.search_readings` shares one
  over the fits of every reading).

:func:`progress` makes a bar (``enabled=True`` forces it also when stderr is not a
terminal), :func:`bar_for` turns a ``progress`` argument into a bar, :func:`note` prints a
line above the bar (a status line: it is shown also when stderr is not a terminal, so that
a log says what the run is doing), :class:`CallbackBar` adapts per-iteration callbacks to a
bar, and :func:`ipopt_iterations` is the ``iteration_callback`` of an IPOPT ``nlpsol`` that
feeds one.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterator
from typing import Any

import casadi as ca
from tqdm import tqdm

__all__ = ["CallbackBar", "bar_for", "ipopt_iterations", "is_enabled", "note", "progress"]


def _stderr_is_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced by an object without isatty, or closed
        return False


def progress(
    total: float | None = None,
    *,
    desc: str = "",
    unit: str = "it",
    enabled: bool | None = None,
    leave: bool = True,
    **options: Any,
) -> tqdm:
    """A ``tqdm`` progress bar on stderr.

    Parameters
    ----------
    total : float, optional
        The number of steps expected (None: a counter without a bar).
    desc : str
        The label in front of the bar.
    unit : str
        What a step is (``"start"``, ``"run"``, ``"it"``), shown with the rate.
    enabled : bool, optional
        ``True`` shows the bar whatever stderr is, ``False`` gives a disabled bar (every call
        a no-op), ``None`` (default) shows it when stderr is a terminal.
    leave : bool
        Keep the finished bar on screen (default True).
    **options
        More ``tqdm`` options (``postfix``, ``initial``, ...).

    Returns
    -------
    tqdm
        Use it as a context manager, so that it is closed (its line ended) also on an error
        or Ctrl-C.
    """
    show = _stderr_is_terminal() if enabled is None else bool(enabled)
    sized = _terminal_columns() > 0  # a terminal that reports no size (a bare pty) gets a fixed width
    options.setdefault("dynamic_ncols", sized)
    if not sized:
        options.setdefault("ncols", 100)
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        disable=not show,
        leave=leave,
        mininterval=0.2,
        **options,
    )


def _terminal_columns() -> int:
    """Columns of the terminal on stderr, 0 when it reports none (or is no terminal)."""
    try:
        return os.get_terminal_size(sys.stderr.fileno()).columns
    except (AttributeError, ValueError, OSError):
        return 0


def is_enabled(value) -> bool:
    """Whether a library function's ``progress`` argument asks for progress: ``True`` or a bar.

    Parameters
    ----------
    value : bool, tqdm or None
        The ``progress`` argument.

    Returns
    -------
    bool
        ``False`` for ``False`` and ``None``; ``ValueError`` for anything but a bool, None or
        a ``tqdm`` bar.
    """
    if value is None or value is False:
        return False
    if value is True or isinstance(value, tqdm):
        return True
    raise ValueError(
        f"progress must be True, False or a progress bar (a tqdm), got {type(value).__name__} {value!r:.40}"
    )


@contextlib.contextmanager
def bar_for(value, total: float | None = None, *, desc: str = "", unit: str = "it") -> Iterator[tqdm]:
    """The bar a library function's ``progress`` argument asks for, as a context manager.

    Parameters
    ----------
    value : bool, tqdm or None
        The ``progress`` argument (module docstring): False or None give a disabled bar,
        True a new bar (shown when stderr is a terminal), a bar is yielded as it is.
    total : float, optional
        Steps expected, for a new bar (a bar passed in keeps its own total).
    desc, unit : str
        Label and step name of a new bar.

    Yields
    ------
    tqdm
        The bar; one made here is closed at the end, one passed in is left open.
    """
    if not is_enabled(value):
        with progress(total, desc=desc, unit=unit, enabled=False) as bar:
            yield bar
        return
    if isinstance(value, tqdm):
        yield value
        return
    with progress(total, desc=desc, unit=unit) as bar:
        yield bar


def note(message: str, value=True) -> None:
    """Print ``message`` as a line of its own on stderr, above any bar, when ``value`` (a
    ``progress`` argument) asks for progress; shown also when stderr is not a terminal.

    Parameters
    ----------
    message : str
        One line (no newline needed).
    value : bool, tqdm or None
        The ``progress`` argument of the caller (default: print).
    """
    if is_enabled(value):
        tqdm.write(message, file=sys.stderr)
        sys.stderr.flush()


class CallbackBar:
    """A per-iteration callback that advances a bar: the adapter from a callback API to
    :func:`progress`.

    Each call ``adapter(event)`` sets the bar to ``position(event)`` (or advances it by one
    when ``position`` is None) and shows ``describe(event)`` after it.

    Parameters
    ----------
    bar : tqdm
        The bar to advance (from :func:`progress` or :func:`bar_for`).
    describe : callable, optional
        ``event -> str``, the text after the bar (e.g. the cost of an iterate).
    position : callable, optional
        ``event -> int``, the bar's new count (e.g. the iteration number).
    """

    def __init__(
        self,
        bar: tqdm,
        describe: Callable[[Any], str] | None = None,
        position: Callable[[Any], int] | None = None,
    ) -> None:
        self.bar, self.describe, self.position = bar, describe, position

    def __call__(self, event=None) -> None:
        """Advance the bar for one ``event`` (see the class docstring).

        Parameters
        ----------
        event : object, optional
            What the callback API passes (an iterate, a ``SolverProgress``, ...).
        """
        if self.position is None:
            self.bar.update(1)
        else:
            self.bar.update(max(int(self.position(event)) - self.bar.n, 0))
        if self.describe is not None:
            self.bar.set_postfix_str(self.describe(event), refresh=False)


class _IpoptIterations(ca.Callback):
    """``nlpsol``'s ``iteration_callback``: calls ``on_iteration(objective)`` after every
    iteration and returns 0 (go on)."""

    def __init__(
        self, name: str, solver_sizes: dict[str, int], on_iteration: Callable[[float], None]
    ) -> None:
        ca.Callback.__init__(self)
        self._sizes, self._on_iteration = solver_sizes, on_iteration
        self.construct(name, {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = {"f": 1, "x": "x", "lam_x": "x", "g": "g", "lam_g": "g", "lam_p": "p"}[ca.nlpsol_out(i)]
        return ca.Sparsity.dense(n if isinstance(n, int) else self._sizes[n], 1)

    def eval(self, arg):
        self._on_iteration(float(arg[ca.nlpsol_out().index("f")]))
        return [0]


def ipopt_iterations(name: str, n_x: int, n_g: int, n_p: int, bar: tqdm) -> _IpoptIterations:
    """An ``iteration_callback`` for an IPOPT ``casadi.nlpsol`` that advances ``bar`` by one
    per iteration and shows the objective.

    Parameters
    ----------
    name : str
        Name of the callback Function.
    n_x, n_g, n_p : int
        Numbers of variables, constraints and parameters of the problem.
    bar : tqdm
        The bar to advance.

    Returns
    -------
    casadi.Callback
        Pass it as ``{"iteration_callback": cb}`` in the ``nlpsol`` options, and keep a
        reference to it while the solver lives.
    """
    adapter = CallbackBar(bar, lambda f: f"objective {f:.4g}")
    return _IpoptIterations(name, {"x": int(n_x), "g": int(n_g), "p": int(n_p)}, adapter)
