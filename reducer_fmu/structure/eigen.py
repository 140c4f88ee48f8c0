"""The dense generalised eigenproblem ``K phi = w^2 M phi`` of an assembled structure, solved once per process.

Building a model's structure solves it for the modal damping (:mod:`.damping`) and its modal
analysis solves it again (:mod:`.modal`, on the symmetrised matrices); jobs and tests build the
same model's structure many times in one process (the quick test tier: 101 solves of 22
distinct matrix pairs, 3.4 of its 4.3 CPU-s in the repeats). :func:`generalized_eigh` keeps the
last few results by the matrices' bytes and hands out copies: a repeat gets bit for bit what
``scipy.linalg.eigh`` gave, and no caller can change another's arrays.
"""
from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import numpy as np
import scipy.linalg

_KEEP = 8  # matrix pairs kept (the default reducer's: 2 x 2 MB of input, 2 MB of modes each)
_CACHE: OrderedDict = OrderedDict()
_LOCK = threading.Lock()


def _key(K: np.ndarray, M: np.ndarray) -> tuple:
    h = hashlib.sha1(usedforsecurity=False)
    for A in (K, M):
        h.update(memoryview(A).cast("B"))
    return K.shape, M.shape, h.digest()


def generalized_eigh(K, M) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.linalg.eigh(K, M)``: ``(w2, Phi)``, new arrays on every call."""
    K = np.ascontiguousarray(K, dtype=float)
    M = np.ascontiguousarray(M, dtype=float)
    key = _key(K, M)
    with _LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
    if hit is None:
        hit = scipy.linalg.eigh(K, M)
        with _LOCK:
            _CACHE[key] = hit
            while len(_CACHE) > _KEEP:
                _CACHE.popitem(last=False)
    return hit[0].copy(), hit[1].copy()
