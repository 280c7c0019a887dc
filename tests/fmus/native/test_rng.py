"""fmus/native/src/rng.c draws numpy's random numbers bit for bit.

SeedSequence pools and generate_state, PCG64's initial state, random_raw, Generator.random()
and Generator.standard_normal() (counting the draws that leave the ziggurat's rectangles for
the tail and the wedges), and the generator state after n draws, against the installed numpy,
through a shared library compiled from rng.c into tmp_path.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import remus_cosim.fmus as fmus_pkg

SRC = Path(fmus_pkg.__file__).parent / "native" / "src"
CC = shutil.which("gcc") or shutil.which("cc")

# Exposes rng.h to ctypes over arrays, and classifies each standard normal by the first raw
# word it reads (on a copy of the generator), so the test can see the tail and wedge paths ran.
SHIM = r"""
#include <string.h>
#include "rng.h"
#include "ziggurat_tables.h"

static void load(RngPcg64 *g, const uint64_t s[4]) {
    g->state.hi = s[0]; g->state.lo = s[1]; g->inc.hi = s[2]; g->inc.lo = s[3];
}
static void save(const RngPcg64 *g, uint64_t s[4]) {
    s[0] = g->state.hi; s[1] = g->state.lo; s[2] = g->inc.hi; s[3] = g->inc.lo;
}
void shim_pool(const uint64_t *e, size_t n, uint32_t *pool) { rng_seed_sequence_pool(e, n, pool); }
void shim_state64(const uint32_t *pool, uint64_t *out, size_t n) {
    rng_seed_sequence_generate_state64(pool, out, n);
}
void shim_seed(const uint64_t *e, size_t n, uint64_t s[4]) {
    RngPcg64 g; rng_pcg64_seed(&g, e, n); save(&g, s);
}
void shim_raw(uint64_t s[4], uint64_t *out, size_t n) {
    RngPcg64 g; size_t i; load(&g, s);
    for (i = 0; i < n; i++) out[i] = rng_pcg64_next64(&g);
    save(&g, s);
}
void shim_random(uint64_t s[4], double *out, size_t n) {
    RngPcg64 g; size_t i; load(&g, s);
    for (i = 0; i < n; i++) out[i] = rng_random(&g);
    save(&g, s);
}
void shim_normal(uint64_t s[4], double *out, size_t n, long *tail, long *wedge) {
    RngPcg64 g, peek; size_t i; load(&g, s);
    for (i = 0; i < n; i++) {
        uint64_t r, rabs; unsigned idx;
        peek = g;
        r = rng_pcg64_next64(&peek);
        idx = (unsigned)(r & 0xffu);
        rabs = (r >> 9) & UINT64_C(0x000fffffffffffff);
        if (rabs >= ki_double[idx]) { if (idx == 0) ++*tail; else ++*wedge; }
        out[i] = rng_standard_normal(&g);
    }
    save(&g, s);
}
"""

U64P = ctypes.POINTER(ctypes.c_uint64)


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler (gcc or cc) on PATH")
    d = tmp_path_factory.mktemp("rng")
    (d / "shim.c").write_text(SHIM)
    so = d / "librng.so"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wshadow",
                    "-Wconversion", "-O2", "-fPIC", "-shared", "-I", str(SRC),
                    str(SRC / "rng.c"), str(d / "shim.c"), "-o", str(so), "-lm"],
                   check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(so))


def ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.c_void_p)


def c_seed(lib, entropy: list[int]) -> np.ndarray:
    e = np.array(entropy, dtype=np.uint64)
    s = np.zeros(4, dtype=np.uint64)
    lib.shim_seed(ptr(e), ctypes.c_size_t(len(e)), ptr(s))
    return s


def as_state(s: np.ndarray) -> dict:
    """numpy's PCG64 bit_generator.state of the C state (hi, lo, inc hi, inc lo)."""
    hi, lo, ihi, ilo = (int(x) for x in s)
    return {"bit_generator": "PCG64", "state": {"state": (hi << 64) | lo, "inc": (ihi << 64) | ilo},
            "has_uint32": 0, "uinteger": 0}


def np_bg(entropy) -> np.random.PCG64:
    return np.random.PCG64(np.random.SeedSequence(entropy))


ENTROPIES = [0, 1, 7, 12345, 2**31 - 1, 2**32 - 1, 2**32, 2**63 + 5, 2**64 - 1,
             [0, 0], [0, 6], [42, 3], [2**32 - 1, 6], [2**31 - 1, 2], [1, 2, 3, 4, 5, 6],
             [2**40, 2**64 - 1, 0, 9]]


@pytest.mark.parametrize("entropy", ENTROPIES, ids=str)
def test_seed_sequence_pool_and_state_equal_numpy(lib, entropy):
    ent = entropy if isinstance(entropy, list) else [entropy]
    e = np.array(ent, dtype=np.uint64)
    pool = np.zeros(4, dtype=np.uint32)
    lib.shim_pool(ptr(e), ctypes.c_size_t(len(e)), ptr(pool))
    ss = np.random.SeedSequence(entropy)
    np.testing.assert_array_equal(pool, ss.pool)
    for n in (1, 4, 7):
        out = np.zeros(n, dtype=np.uint64)
        lib.shim_state64(ptr(pool), ptr(out), ctypes.c_size_t(n))
        np.testing.assert_array_equal(out, ss.generate_state(n, np.uint64))
    # PCG64(int) and PCG64(SeedSequence([...])) start from the same state as numpy's
    assert as_state(c_seed(lib, ent)) == np.random.PCG64(entropy).state


def test_seed_sequence_over_many_seed_channel_pairs(lib):
    rng = np.random.default_rng(2024)
    seeds = [0, 2**32 - 1, *rng.integers(0, 2**32, 60).tolist()]
    for seed in seeds:
        for i in range(7):
            assert as_state(c_seed(lib, [seed, i])) == np_bg([seed, i]).state, (seed, i)


def test_random_raw_and_random_equal_numpy(lib):
    for entropy in ([0, 0], [7, 5], [2**32 - 1, 6]):
        s = c_seed(lib, entropy)
        raw = np.zeros(5000, dtype=np.uint64)
        lib.shim_raw(ptr(s), ptr(raw), ctypes.c_size_t(raw.size))
        bg = np_bg(entropy)
        np.testing.assert_array_equal(raw, bg.random_raw(raw.size))
        u = np.zeros(100_000)
        lib.shim_random(ptr(s), ptr(u), ctypes.c_size_t(u.size))
        gen = np.random.Generator(bg)
        assert u.tobytes() == gen.random(u.size).tobytes()
        assert as_state(s) == bg.state


@pytest.mark.parametrize("entropy", [[0, 0], [1, 4], [123456789, 2]], ids=str)
def test_standard_normal_equals_numpy_bit_for_bit(lib, entropy):
    n = 1_000_000
    s = c_seed(lib, entropy)
    out = np.zeros(n)
    tail, wedge = ctypes.c_long(0), ctypes.c_long(0)
    lib.shim_normal(ptr(s), ptr(out), ctypes.c_size_t(n), ctypes.byref(tail),
                    ctypes.byref(wedge))
    bg = np_bg(entropy)
    ref = np.random.Generator(bg).standard_normal(n)
    bad = np.flatnonzero(out.view(np.uint64) != ref.view(np.uint64))
    assert bad.size == 0, f"{bad.size} draws differ, first at {bad[:5]}"
    # the slow paths ran many times (expected ~1e6 * 0.7 % wedges, ~1e6 / 256 * 0.1 tails)
    assert tail.value > 100 and wedge.value > 3000, (tail.value, wedge.value)
    assert as_state(s) == bg.state


def test_sensor_draw_pattern_and_state_after_n_draws(lib):
    """The sensors' per-sample pattern (2n normals, one uniform), state compared every time."""
    s = c_seed(lib, [3, 4])
    bg = np_bg([3, 4])
    gen = np.random.Generator(bg)
    for k in range(2000):
        m = 1 + k % 3
        z = np.zeros(2 * m)
        lib.shim_normal(ptr(s), ptr(z), ctypes.c_size_t(2 * m), ctypes.byref(ctypes.c_long()),
                        ctypes.byref(ctypes.c_long()))
        u = np.zeros(1)
        lib.shim_random(ptr(s), ptr(u), ctypes.c_size_t(1))
        assert z.tobytes() == gen.standard_normal(2 * m).tobytes()
        assert u[0] == gen.random()
        assert as_state(s) == bg.state
