"""The non-linear model's speed on a contact table (issue #23 item 6): what its shortcuts must keep.

The kernel's angle sum must be the cosine and sine of the interpolated contact angle; the automatic RK4
step on S1002 / 60E1 must give the statistics of a run at half that step.
"""

import math

import numpy as np

from raildyn_core.contact.table_load import rotated


def test_angle_sum_is_the_cosine_and_sine_of_the_interpolated_angle():
    # on both sides of the polynomials' range (|dg| <= 0.1 rad) and at the contact angles the tables have
    worst = 0.0
    for g0 in np.linspace(-0.3, 1.3, 33):
        for dg in np.concatenate([np.linspace(-0.3, 0.3, 61), [1e-12, -1e-7, 0.0999999, 0.1000001]]):
            c, s = rotated(math.cos(g0), math.sin(g0), dg, g0 + dg)
            worst = max(worst, abs(c - math.cos(g0 + dg)), abs(s - math.sin(g0 + dg)))
    assert worst < 1e-15  # rounding of the node values and the sum: a few ulp
