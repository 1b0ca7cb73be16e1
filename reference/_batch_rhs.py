"""The closed-form right-hand side of the numba batch kernel (``reference._batch_numba``).

A module of its own so that the kernel and its generated, unrolled loops
(``reference._dop853_unrolled``) both import it.
"""

import numba


@numba.njit(cache=True)
def _rhs(cpl, gyr, grv, fol, y, w, out):
    """Closed form of TwoBarColumnModel.rhs for one state (see the module docstring);
    w = (w_k, w_g, w_F, w_c1, w_c2)."""
    wk, wg, wf, wc1, wc2 = w[0], w[1], w[2], w[3], w[4]
    q1, q2, w1, w2 = y[0], y[1], y[2], y[3]
    c = cpl(q1, q2)
    s = gyr(q1, q2)
    g1, g2 = grv(q1, q2)
    p = fol(q1, q2)
    d2 = wc2 * (w2 - w1)
    r1 = -s * w2 * w2 - wk * (2.0 * q1 - q2) + wg * g1 + wf * p - wc1 * w1 + d2
    r2 = s * w1 * w1 - wk * (q2 - q1) + wg * g2 - d2
    inv_det = 1.0 / (3.0 - c * c)
    out[0] = w1
    out[1] = w2
    out[2] = (r1 - c * r2) * inv_det
    out[3] = (3.0 * r2 - c * r1) * inv_det
