"""The paper's static triggers (28)/(38), fired by (29)/(39):

    Y = |z| - rho (k_a |e|^a + k_b |e|^b + k_lin |e|) - k_0,    fire when Y >= 0

rho is rho_p or rho_nu of the joint, k_0 the law's own (k4 or k8): a relative threshold on the
law's output with an absolute floor k_0.
"""

from __future__ import annotations


class Paper:
    def __init__(self, rho: float, k_0: float):
        self.rho, self.k_0 = rho, k_0

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        return force or abs(z) - self.rho * part - self.k_0 >= 0.0   # (28)-(29), (38)-(39)
