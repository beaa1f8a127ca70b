"""
Seeded random streams, one per name: the sensor noise, multisine phases, PRBS, faults.

``SeedSequence(seed, spawn_key=prefix + sha256(name))`` (the name's first 16 SHA-256 bytes as
four little-endian 32-bit words): a stream depends only on the run seed and its own name, so
the same seed gives the same draws to the bit and adding a sensor or a fault changes no other
stream.
"""

import hashlib

import numpy as np


def named_stream(seed: int, name: str, prefix: tuple = ()) -> np.random.Generator:
    """Return the PCG64 generator of ``name`` under ``seed`` (``prefix``: leading key words)."""
    digest = hashlib.sha256(name.encode()).digest()
    key = tuple(prefix) + tuple(int.from_bytes(digest[i:i + 4], 'little')
                                for i in range(0, 16, 4))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=key)))
