"""numpy's summation orders, replicated in compiled loops so results equal the numpy expressions bit for bit.

Floating-point sums depend on their order. The coupling study's accumulators were numpy
expressions, and a compiled rewrite must give the same numbers: a model's torque error
``H_s qdd - H qdd`` is a difference of nearly equal sums, so a different order changes an
error of a dropped, nearly zero coupling entirely (both values being rounding noise of the
size ``eps |H qdd|``). Each function here is the order of one numpy routine:

* :func:`einsum_sum`: ``np.einsum("kij,kj->ki", ...)`` and ``np.einsum("i,i", ...)`` on a
  contiguous axis: numpy's SIMD dot product at the x86-64-v2 baseline of its wheels, two
  lanes (even and odd indices), blocks of 8 taken last pair first, lanes added at the end,
  multiplies and adds rounded apart (no FMA);
* :func:`pairwise_sum`: ``x.sum(axis=-1)``: a plain loop below 8 terms, else numpy's eight
  accumulators of its pairwise summation (rows shorter than its 128-term block).

Where numpy takes other kernels (another CPU baseline, an FMA unit in the SIMD path), the
results differ by rounding only (tests/test_coupling_kernels.py checks both).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def einsum_sum(p, n):  # pragma: no cover - compiled
    """``sum(p[:n])`` in the order of numpy's einsum dot product of which ``p`` are the products."""
    even = 0.0
    odd = 0.0
    j = 0
    while n - j >= 8:
        for q in range(3, -1, -1):
            even += p[j + 2 * q]
            odd += p[j + 2 * q + 1]
        j += 8
    while j < n:
        even += p[j]
        odd += p[j + 1] if j + 1 < n else 0.0
        j += 2
    return (even + odd) + 0.0


@njit(cache=True, inline="always")
def pairwise_sum(p, n):  # pragma: no cover - compiled
    """``p[:n].sum()`` in numpy's order, for ``n`` up to 128 (one pairwise block)."""
    if n < 8:
        total = 0.0
        for j in range(n):
            total += p[j]
        return total
    r0, r1, r2, r3, r4, r5, r6, r7 = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    j = 8
    while j <= n - 8:
        r0 += p[j]
        r1 += p[j + 1]
        r2 += p[j + 2]
        r3 += p[j + 3]
        r4 += p[j + 4]
        r5 += p[j + 5]
        r6 += p[j + 6]
        r7 += p[j + 7]
        j += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while j < n:
        total += p[j]
        j += 1
    return total
