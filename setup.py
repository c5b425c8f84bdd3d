"""The compiled kernel of the dynamics (issue 12); everything else is in pyproject.toml."""

from Cython.Build import cythonize
from setuptools import Extension, setup

setup(ext_modules=cythonize(
    [Extension("octopod._nekernel", ["src/octopod/_nekernel.pyx"], extra_compile_args=["-O3"])],
    compiler_directives={"language_level": 3}))
