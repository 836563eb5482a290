"""The optional C kernel of quantum.trisolve; everything else is in pyproject.toml.

optional=True: without a C compiler the install still succeeds and SuperLU's own solve
serves (the same results, slower: see quantum/trisolve.py).
"""

import sys

from setuptools import Extension, setup

flags = [] if sys.platform == "win32" else ["-O3", "-std=c99"]
setup(ext_modules=[Extension("quantum._trisolve", ["quantum/_trisolve.c"], optional=True,
                             extra_compile_args=flags)])
