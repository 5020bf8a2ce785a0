"""Kymatio 0.3 reference scattering coefficients for the Rust tests in kymatio.rs.

Prints one JSON object: for each configuration, the filter-bank parameters (xi, sigma, j of the
first- and second-order wavelets), the padded length and the coefficients (paths x frames, in
Kymatio's order) of the fixed test signal defined by test_signal(). Requires kymatio==0.3.0.
"""
import json
import math
import sys

import numpy as np
from kymatio.numpy import Scattering1D

# (N, T, J, Q1, Q2, oversampling); mirrored in kymatio.rs.
CONFIGS = [
    (2048, 64, 6, 8, 1, 0),
    (4096, 256, 8, 8, 1, 1),
    (8192, 1024, 10, 8, 1, 1),
]


def test_signal(n):
    """Two tones, a chirp and a bump: the same formula as test_signal in kymatio.rs."""
    t = np.arange(n, dtype=float)
    return (np.sin(2 * math.pi * 0.013 * t)
            + 0.5 * np.cos(2 * math.pi * 0.11 * t + 0.3)
            + 0.3 * np.sin(2 * math.pi * (0.001 * t + 0.1 * t * t / n))
            + 0.8 * np.exp(-((t - n / 3.0) / 40.0) ** 2))


def main():
    out = []
    for (n, t, j, q1, q2, os) in CONFIGS:
        s = Scattering1D(J=j, shape=n, Q=(q1, q2), T=t, oversampling=os)
        coefs = s(test_signal(n))
        out.append({
            "n": n, "t": t, "j": j, "q1": q1, "q2": q2, "oversampling": os,
            "padded_len": int(len(s.phi_f["levels"][0])),
            "psi1": [[p["xi"], p["sigma"], p["j"]] for p in s.psi1_f],
            "psi2": [[p["xi"], p["sigma"], p["j"]] for p in s.psi2_f],
            "phi_sigma": s.phi_f["sigma"],
            "paths": int(coefs.shape[0]),
            "frames": int(coefs.shape[1]),
            "coefficients": coefs.ravel().tolist(),
        })
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
