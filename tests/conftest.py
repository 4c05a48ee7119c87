"""The test session runs with the ground station's numerics pins (groundstation/numerics.py), as
``python -m groundstation`` and ``python -m bo_service`` do: set here, before NumPy, OpenCV, JAX or torch
is imported, they hold for the pytest process and every process a test starts. A test that compares a
run in this process with one in a child (a study resumed after kill -9, a Ray campaign against a local
one) then compares like with like on an AVX-512 CPU as well as on an AVX2 one."""

from groundstation.numerics import pin_numerics

pin_numerics()
