"""Scrambled Sobol points, the same as ``scipy.stats.qmc.Sobol``, without importing scipy.stats.

The global phase screens one scrambled Sobol sample per run. Importing
``scipy.stats`` for it costs 0.5-1 s (it loads every distribution, scipy.optimize's
siblings and their docstrings), more than the screen itself, in every
``qcar optimize`` and ``qcar pareto``. :func:`scrambled_sobol` computes the
same points from the same Joe-Kuo direction numbers (read from the file scipy
ships, ``scipy/stats/_sobol_direction_numbers.npz``, without importing the
package) and the same random draws (LMS + digital shift from
``numpy.random.default_rng(seed)``), bit for bit: tested equal to
``qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)``. If the file is not
where scipy keeps it, scipy.stats itself is used.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

#: Bits of every coordinate (scipy's default).
BITS = 30


def _direction_numbers(d: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(poly, vinit)`` of the first ``d`` dimensions from scipy's data file, or None."""
    spec = importlib.util.find_spec("scipy.stats")  # imports scipy (light), not scipy.stats
    for folder in (spec.submodule_search_locations or []) if spec else []:
        path = Path(folder) / "_sobol_direction_numbers.npz"
        if path.is_file():
            with np.load(path) as dns:
                return dns["poly"][:d].astype(np.uint64), dns["vinit"][:d].astype(np.uint64)
    return None


def _matrix(poly: np.ndarray, vinit: np.ndarray, d: int) -> np.ndarray:
    """Direction integers v (d, BITS), as scipy's ``_initialize_v`` (Bratley and Fox, 1988)."""
    v = np.zeros((d, BITS), dtype=np.uint64)
    v[0, :] = 1
    for j in range(1, d):
        p = int(poly[j])
        m = p.bit_length() - 1
        row = [int(x) for x in vinit[j, :m]]
        for i in range(m, BITS):
            new = row[i - m]
            for k in range(m):
                if (p >> (m - 1 - k)) & 1:
                    new ^= (2 << k) * row[i - k - 1]
            row.append(new)
        v[j, :] = row[:BITS]
    return v << np.arange(BITS - 1, -1, -1, dtype=np.uint64)  # column c times 2^(BITS-1-c)


def _parity(x: np.ndarray) -> np.ndarray:
    """Parity (0/1) of every element's set bits (unsigned integers below 2^32)."""
    x = x ^ (x >> np.uint64(16))
    x = x ^ (x >> np.uint64(8))
    x = x ^ (x >> np.uint64(4))
    x = x ^ (x >> np.uint64(2))
    x = x ^ (x >> np.uint64(1))
    return x & np.uint64(1)


def scrambled_sobol(d: int, m: int, seed: int) -> np.ndarray:
    """The first ``2**m`` points of the scrambled Sobol sequence in ``[0, 1)^d``.

    Parameters
    ----------
    d : int
        Dimensions, >= 1.
    m : int
        log2 of the number of points, >= 0.
    seed : int
        Seed of ``numpy.random.default_rng`` for the scrambling.

    Returns
    -------
    ndarray, shape (2**m, d)
        The points, equal to ``scipy.stats.qmc.Sobol(d, scramble=True,
        seed=seed).random_base2(m)``.
    """
    dns = _direction_numbers(d)
    if dns is None or len(dns[0]) < d:  # not scipy's usual layout: ask scipy itself
        from scipy.stats import qmc

        return qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)
    v = _matrix(*dns, d)
    rng = np.random.default_rng(seed)
    # the draws in scipy's order: the shift bits, then the lower-triangular scramble matrices
    shift_bits = rng.integers(2, size=(d, BITS), dtype=np.uint32).astype(np.uint64)
    ltm = np.tril(rng.integers(2, size=(d, BITS, BITS), dtype=np.uint32)).astype(np.uint64)
    ltm[:, np.arange(BITS), np.arange(BITS)] = 1
    shift = shift_bits @ (np.uint64(1) << np.arange(BITS, dtype=np.uint64))
    rows = ltm @ (np.uint64(1) << np.arange(BITS - 1, -1, -1, dtype=np.uint64))  # (d, BITS) row ints
    # scrambled v[j, c]: bit (BITS-1-p) is the parity of row p AND v[j, c]
    bits = _parity(rows[:, :, None] & v[:, None, :])  # (d, p, c)
    weight = np.uint64(1) << np.arange(BITS - 1, -1, -1, dtype=np.uint64)  # p -> 2^(BITS-1-p)
    sv = (bits * weight[None, :, None]).sum(axis=1)  # (d, c)
    n = 2 ** m
    # Gray-code order: point i+1 flips direction (number of trailing ones of i)
    i = np.arange(n - 1, dtype=np.uint64)
    low = np.zeros(n - 1, dtype=np.int64)
    rest = i.copy()
    while np.any(rest & np.uint64(1)):
        ones = (rest & np.uint64(1)).astype(bool)
        low += ones
        rest = np.where(ones, rest >> np.uint64(1), np.uint64(0))
    quasi = np.vstack([shift[None, :], sv[:, low].T])
    quasi = np.bitwise_xor.accumulate(quasi, axis=0)
    return quasi.astype(np.float64) * (1.0 / 2 ** BITS)
