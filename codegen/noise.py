"""The counter-based random numbers of the environment, in Python; its twin is ``codegen/noise.h``.

Every random number of an environment run -- sensor noise, DVL dropouts,
the Gauss-Markov current -- is a pure function of four integers:

    (seed, run, stream, counter)  ->  64 random bits,

so run ``k`` with seed ``s`` is the same on any machine, with any number of
threads and any chunking of a batch: nothing depends on the order in which
draws are made.  The bits come from splitmix64's finaliser (Steele, Lea and
Flood 2014, the seeding function of xoshiro) used as a hash:

    mix(z)      = splitmix64 finaliser of z
    h(a, b)     = mix(a XOR mix(b + GOLDEN))
    key         = h(h(mix(seed + GOLDEN), run), stream)
    bits(n)     = h(key, n)

Normal deviates use Marsaglia's polar method on two uniforms in [-1, 1)
(exact: 53-bit integers times a power of two), with a logarithm written here
from +, -, *, / only (:func:`log_unit`), so the C and the Python twin do the
same IEEE operations and agree to the bit on any platform whose C compiler
does not contract ``a * b + c`` into an FMA (the environment library is built
with ``-ffp-contract=off``).  A test draws thousands of values from both and
compares them bit for bit.
"""

from __future__ import annotations

import math

MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15
#: Streams of one run (the C twin uses the same numbers): sensor channels 0..9 in
#: :data:`CHANNELS` order, the DVL dropout, then the three Gauss-Markov current components (11-13), then
#: the waves' frequencies and phases (counter 2 i: component i's frequency in its bin, 2 i + 1: its phase).
STREAM_DROPOUT = 10
STREAM_CURRENT = 11
STREAM_WAVES = 14
#: Attempts of the polar method per deviate (each succeeds with probability pi/4).
POLAR_ATTEMPTS = 64
LN2 = 0.6931471805599453
SQRT_HALF = 0.7071067811865476
#: Terms of the atanh series of :func:`log_unit`: |r| <= 0.1716, so r^22/23 < 1e-17.
LOG_TERMS = 11


def mix(z: int) -> int:
    """splitmix64's finaliser: a bijection of 64-bit integers with full avalanche."""
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _h(a: int, b: int) -> int:
    return mix(a ^ mix((b + GOLDEN) & MASK))


def stream_key(seed: int, run: int, stream: int) -> int:
    """The key of one stream of one run (see the module docstring)."""
    return _h(_h(mix((seed + GOLDEN) & MASK), run & MASK), stream & MASK)


def bits(key: int, counter: int) -> int:
    """64 random bits number ``counter`` of a stream."""
    return _h(key, counter & MASK)


def uniform(key: int, counter: int) -> float:
    """A uniform deviate in [0, 1) with 53 random bits (exact)."""
    return (bits(key, counter) >> 11) * 2.0 ** -53


def log_unit(s: float) -> float:
    """Natural logarithm of ``0 < s`` from basic IEEE operations only (the C twin does the same).

    ``s = m 2^e`` with m in [sqrt(1/2), sqrt(2)) (frexp is exact), and
    ``ln m = 2 atanh(r)``, ``r = (m - 1) / (m + 1)``, summed by Horner.
    Accurate to about 1 ulp; what matters here is that both twins compute it
    identically.
    """
    m, e = math.frexp(s)
    if m < SQRT_HALF:
        m, e = m * 2.0, e - 1
    r = (m - 1.0) / (m + 1.0)
    r2 = r * r
    acc = 1.0 / (2 * LOG_TERMS - 1)
    for k in range(LOG_TERMS - 2, -1, -1):
        acc = acc * r2 + 1.0 / (2 * k + 1)
    return e * LN2 + 2.0 * r * acc


def normal(key: int, counter: int) -> float:
    """A standard normal deviate number ``counter`` of a stream (Marsaglia's polar method).

    Attempt ``a`` uses the bits of counters ``counter * 2 * POLAR_ATTEMPTS + 2 a``
    and ``+ 2 a + 1``; the deviate is 0 if all attempts fail (probability
    (1 - pi/4)^64, about 1e-43).
    """
    base = counter * 2 * POLAR_ATTEMPTS
    for a in range(POLAR_ATTEMPTS):
        u1 = (bits(key, base + 2 * a) >> 11) * 2.0 ** -52 - 1.0
        u2 = (bits(key, base + 2 * a + 1) >> 11) * 2.0 ** -52 - 1.0
        s = u1 * u1 + u2 * u2
        if 0.0 < s < 1.0:
            return u1 * math.sqrt(-2.0 * log_unit(s) / s)
    return 0.0
