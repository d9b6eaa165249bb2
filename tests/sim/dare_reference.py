#!/usr/bin/python3
"""Prints the reference DARE solution used by tests/sim/lqr_test.cc (DoubleIntegrator...).

Independent implementation: scipy.linalg.solve_discrete_are (Debian python3-scipy 1.10).
Run: /usr/bin/python3 tests/sim/dare_reference.py
"""
import numpy as np
import scipy.linalg

# Double integrator sampled at T = 0.1 s with a zero-order hold.
T = 0.1
A = np.array([[1.0, T], [0.0, 1.0]])
B = np.array([[0.5 * T * T], [T]])
Q = np.diag([1.0, 0.5])
R = np.array([[0.2]])
P = scipy.linalg.solve_discrete_are(A, B, Q, R)
print(repr(P.tolist()))
