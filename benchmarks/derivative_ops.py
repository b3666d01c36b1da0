"""Operations of the linearization ``A, B`` two ways, on serial chains of 7 to 40 joints:
the robot's ``linearization`` Function (``d qdd / d(q, qd) = -D^-1 d ID / d(q, qd)`` at
``qdd = FD``, ``B = D^-1`` through the ``LDL^T`` factors) against the Jacobian of its forward
dynamics (ABA) by automatic differentiation, the way it was built before.

Run ``python -m benchmarks.derivative_ops`` from the repository.  Counts are after CasADi's
common-subexpression elimination (:func:`benchmarks.scaling.n_ops`); the ratio is ``ours /
AD of ABA``, and the growth the slope of ``log ops`` over ``log n`` from the first to the last
size.  Both give the same ``A, B`` (checked to 1e-12 relative at a random state).
"""

from __future__ import annotations

import argparse
import math

import casadi as ca
import numpy as np

from .scaling import chain, n_ops

SIZES = (7, 12, 20, 40)


def _ad_of_aba(robot) -> ca.Function:
    """``A, B`` as the Jacobians of the state derivative (the forward dynamics)."""
    f = robot.functions["state_derivative"]
    x, u, F, p = f.sx_in()
    xdot = f(x, u, F, p)
    return ca.Function("ad_of_aba", [x, u, F, p], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    args = parser.parse_args(argv)
    rows = []
    print(f"{'joints':>6} {'ours':>9} {'AD of ABA':>10} {'ratio':>6}")
    for n in args.sizes:
        robot = chain(n)
        ours, ad = robot.functions["linearization"], _ad_of_aba(robot)
        rng = np.random.default_rng(0)
        args_ = (
            rng.normal(size=2 * n),
            rng.normal(size=n),
            np.zeros(robot.n_wrench),
            robot.inertial_parameters(),
        )
        for a, b in zip(ours(*args_), ad(*args_), strict=True):
            a, b = np.array(a), np.array(b)
            assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), n
        rows.append((n, n_ops(ours), n_ops(ad)))
        print(f"{n:>6} {rows[-1][1]:>9} {rows[-1][2]:>10} {rows[-1][1] / rows[-1][2]:>6.3f}", flush=True)
    if len(rows) > 1:
        (n0, a0, b0), (n1, a1, b1) = rows[0], rows[-1]
        slope = math.log(n1 / n0)
        print(
            f"growth n^{math.log(a1 / a0) / slope:.2f} (ours), n^{math.log(b1 / b0) / slope:.2f} (AD of ABA)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
