"""Code generation: C from the named Functions, compiled strictly, loaded back fast.

* :func:`generate_c` -- C and a documented header from Functions (CasADi's C as
  emitted, deterministic); :class:`~.interface.FunctionInterface` describes each
  function's inputs, outputs and work sizes for the header and the bundle's README.
* :func:`compile_functions` -- a cached shared library loaded with ``casadi.external``.
* :class:`CompiledRobot` -- ``model.compiled()``, the fast call path from Python, with
  the nominal inertial parameters as the default of ``p``.
* :func:`~.bundle.write_bundle` -- the self-contained deployment folder of
  ``casadi-manip codegen``, for any robot;
  :func:`~.wheeled_bundle.write_wheeled_bundle` -- that of a whole-body law on a wheeled
  robot (``casadi-manip codegen --base``).

Every build uses :data:`~.compiler.STRICT_FLAGS` (``-Wall -Wextra -Werror
-Wno-unused-parameter``).
"""

from .compiled import CompiledRobot
from .compiler import CompilationError, CompilerNotFoundError, cache_dir, find_compiler
from .generate import generate_c, lean
from .library import compile_functions

__all__ = [
    "CompilationError",
    "CompiledRobot",
    "CompilerNotFoundError",
    "cache_dir",
    "compile_functions",
    "find_compiler",
    "generate_c",
    "lean",
]
