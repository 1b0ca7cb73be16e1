"""From the N-link chain to Beck's continuous column.

* ``coalescence`` - the lowest load at which two squared frequencies of a linear,
  non-symmetric (circulatory) pencil K(p) - omega^2 M coalesce: the flutter load,
  shared by the chain and the beam finite elements.
* ``chain``       - the linearized N-link chain (mass, spring, self-weight and follower
  matrices for any N) and its mapping to the continuum.
* ``beck``        - Beck's continuous column from its characteristic equation.
* ``beam_fem``    - Euler-Bernoulli Hermite-cubic beam elements with the geometric
  stiffness of the axial load and the follower-load stiffness.
* ``convergence`` - fitted error laws and repeated Richardson extrapolation.

Dimensionless continuum variables throughout: load p = P L_total^2 / EI, frequency
Omega^2 = rho A omega^2 L_total^4 / EI.
"""
