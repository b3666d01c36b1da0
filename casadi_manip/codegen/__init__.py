"""Code generation: C from the named Functions, compiled strictly, loaded back fast.

* :func:`generate_c` -- C and header from Functions (deterministic).
* :func:`compile_functions` -- a cached shared library loaded with ``casadi.external``.
* :class:`CompiledRobot` -- ``robot.compiled()``, the fast call path from Python.
* :func:`write_bundle` -- the self-contained deployment folder of ``casadi-manip codegen``.
"""

from .compiled import CompiledRobot
from .compiler import CompilationError, CompilerNotFoundError, cache_dir, find_compiler
from .generate import generate_c, lean
from .library import compile_functions

__all__ = ["CompilationError", "CompiledRobot", "CompilerNotFoundError", "cache_dir", "compile_functions",
           "find_compiler", "generate_c", "lean"]
