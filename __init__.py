"""auvdepth: robust depth control of a hybrid AUV (Tran, Pham, Choi 2021).

Subpackages
-----------
model
    Vehicle parameter files, the symbolic 6-DOF model (eqs. 1-8) and trim.
control
    Depth-plane model (eqs. 9-13), NDO (eq. 14), backstepping law (eqs. 16-26),
    baselines, Lyapunov analysis (eqs. 27-37), simulation and metrics.
codegen
    C code generation, build cache and the compiled closed-loop runner.
scripts
    The ``auvdepth`` command line (thin wrappers only).
"""

__version__ = "0.1.0"
