"""The compiled kernels of the dynamics and the joint kinematics (issue 12) and of the needed friction (issue 15) and the actuator sizing's per-chunk loops and the writer's record batches (issue 12); everything else is in pyproject.toml."""

from Cython.Build import cythonize
from setuptools import Extension, setup

setup(ext_modules=cythonize(
    [Extension("octopod._nekernel", ["src/octopod/_nekernel.pyx"],
               # (module_blocks the same to the bit as its NumPy twin on every architecture)
               extra_compile_args=["-O3", "-ffp-contract=off"]),
     Extension("octopod._feaskernel", ["src/octopod/_feaskernel.pyx"],
               extra_compile_args=["-O3", "-funroll-loops"]),
     Extension("octopod._kinkernel", ["src/octopod/_kinkernel.pyx"], extra_compile_args=["-O3", "-fno-math-errno"]),
     # the actuator sizing's sums in the reference's order, to the bit: no fused multiply-add
     Extension("octopod._actkernel", ["src/octopod/_actkernel.pyx"],
               extra_compile_args=["-O3", "-ffp-contract=off"]),
     Extension("octopod._blockkernel", ["src/octopod/_blockkernel.pyx"], extra_compile_args=["-O3"])],
    compiler_directives={"language_level": 3}))
