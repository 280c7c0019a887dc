/* numpy's SeedSequence, PCG64 and Generator.random / standard_normal; see rng.h.
 * Follows numpy/random/bit_generator.pyx (SeedSequence), numpy/random/src/pcg64/pcg64.[ch]
 * (the emulated 128-bit path) and numpy/random/src/distributions/distributions.c
 * (random_standard_normal). */
#include "rng.h"

#include <math.h>

#include "ziggurat_tables.h"

/* SeedSequence's hash constants (bit_generator.pyx) */
#define INIT_A 0x43b0d7e5u
#define MULT_A 0x931e8875u
#define INIT_B 0x8b51f9ddu
#define MULT_B 0x58f38dedu
#define MIX_MULT_L 0xca01f9ddu
#define MIX_MULT_R 0x4973f715u
#define XSHIFT 16

/* PCG_DEFAULT_MULTIPLIER_128 */
#define PCG_MULT_HI UINT64_C(2549297995355413924)
#define PCG_MULT_LO UINT64_C(4865540595714422341)

/* ziggurat_constants.h: the right end of the base layer and its inverse */
static const double ziggurat_nor_r = 3.6541528853610087963519472518;
static const double ziggurat_nor_inv_r = 0.27366123732975827203338247596;

static uint32_t hashmix(uint32_t value, uint32_t *hash_const) {
    value ^= *hash_const;
    *hash_const *= MULT_A;
    value *= *hash_const;
    value ^= value >> XSHIFT;
    return value;
}

static uint32_t mix(uint32_t x, uint32_t y) {
    uint32_t result = MIX_MULT_L * x - MIX_MULT_R * y;
    result ^= result >> XSHIFT;
    return result;
}

/* The entropy integers as one stream of 32-bit words, as numpy's _coerce_to_uint32_array
 * concatenates them: each integer little-endian, as many words as it needs (0: one word). */
typedef struct {
    const uint64_t *entropy;
    size_t n, i;   /* the integer being read */
    uint64_t rest; /* what is left of it */
    int started;   /* its first word was taken */
} WordStream;

static int next_word(WordStream *ws, uint32_t *word) {
    for (;;) {
        if (ws->i >= ws->n) return 0;
        if (!ws->started) {
            ws->rest = ws->entropy[ws->i];
            ws->started = 1;
            *word = (uint32_t)(ws->rest & 0xffffffffu);
            ws->rest >>= 32;
            return 1;
        }
        if (ws->rest != 0) {
            *word = (uint32_t)(ws->rest & 0xffffffffu);
            ws->rest >>= 32;
            return 1;
        }
        ws->i++;
        ws->started = 0;
    }
}

void rng_seed_sequence_pool(const uint64_t *entropy, size_t n, uint32_t pool[RNG_POOL_SIZE]) {
    uint32_t hash_const = INIT_A, w;
    WordStream ws;
    size_t i, i_src, i_dst;
    ws.entropy = entropy;
    ws.n = n;
    ws.i = 0;
    ws.rest = 0;
    ws.started = 0;
    /* the entropy up to the pool size; past its end, the hash of 0 */
    for (i = 0; i < RNG_POOL_SIZE; i++) {
        if (!next_word(&ws, &w)) w = 0;
        pool[i] = hashmix(w, &hash_const);
    }
    /* every word into every other, so late bits affect earlier ones */
    for (i_src = 0; i_src < RNG_POOL_SIZE; i_src++)
        for (i_dst = 0; i_dst < RNG_POOL_SIZE; i_dst++)
            if (i_src != i_dst) pool[i_dst] = mix(pool[i_dst], hashmix(pool[i_src], &hash_const));
    /* any remaining entropy, each word into every pool word */
    while (next_word(&ws, &w))
        for (i_dst = 0; i_dst < RNG_POOL_SIZE; i_dst++)
            pool[i_dst] = mix(pool[i_dst], hashmix(w, &hash_const));
}

void rng_seed_sequence_generate_state64(const uint32_t pool[RNG_POOL_SIZE], uint64_t *out,
                                        size_t n_words) {
    uint32_t hash_const = INIT_B;
    size_t i;
    /* 2 n 32-bit words cycling over the pool; word pairs read little-endian as uint64 */
    for (i = 0; i < 2 * n_words; i++) {
        uint32_t data_val = pool[i % RNG_POOL_SIZE];
        data_val ^= hash_const;
        hash_const *= MULT_B;
        data_val *= hash_const;
        data_val ^= data_val >> XSHIFT;
        if (i % 2 == 0)
            out[i / 2] = data_val;
        else
            out[i / 2] |= (uint64_t)data_val << 32;
    }
}

/* The full 128-bit product of two uint64 values, over 32-bit halves. */
static RngU128 mul_64x64(uint64_t a, uint64_t b) {
    const uint64_t a_lo = a & 0xffffffffu, a_hi = a >> 32;
    const uint64_t b_lo = b & 0xffffffffu, b_hi = b >> 32;
    const uint64_t ll = a_lo * b_lo, lh = a_lo * b_hi, hl = a_hi * b_lo, hh = a_hi * b_hi;
    const uint64_t mid = (ll >> 32) + (lh & 0xffffffffu) + (hl & 0xffffffffu);
    RngU128 r;
    r.lo = (mid << 32) | (ll & 0xffffffffu);
    r.hi = hh + (lh >> 32) + (hl >> 32) + (mid >> 32);
    return r;
}

static RngU128 add_128(RngU128 a, RngU128 b) {
    RngU128 r;
    r.lo = a.lo + b.lo;
    r.hi = a.hi + b.hi + (r.lo < a.lo ? 1u : 0u);
    return r;
}

/* state <- state * multiplier + inc (mod 2^128) */
static void pcg_step(RngPcg64 *g) {
    RngU128 p = mul_64x64(g->state.lo, PCG_MULT_LO);
    p.hi += g->state.hi * PCG_MULT_LO + g->state.lo * PCG_MULT_HI;
    g->state = add_128(p, g->inc);
}

void rng_pcg64_set_seed(RngPcg64 *g, const uint64_t seed[4]) {
    RngU128 initstate;
    initstate.hi = seed[0];
    initstate.lo = seed[1];
    /* pcg_setseq_128_srandom_r: inc = (initseq << 1) | 1 */
    g->inc.hi = (seed[2] << 1) | (seed[3] >> 63);
    g->inc.lo = (seed[3] << 1) | 1u;
    g->state.hi = 0;
    g->state.lo = 0;
    pcg_step(g);
    g->state = add_128(g->state, initstate);
    pcg_step(g);
}

void rng_pcg64_seed(RngPcg64 *g, const uint64_t *entropy, size_t n) {
    uint32_t pool[RNG_POOL_SIZE];
    uint64_t seed[4];
    rng_seed_sequence_pool(entropy, n, pool);
    rng_seed_sequence_generate_state64(pool, seed, 4);
    rng_pcg64_set_seed(g, seed);
}

uint64_t rng_pcg64_next64(RngPcg64 *g) {
    uint64_t x;
    unsigned rot;
    pcg_step(g);
    /* XSL-RR: the halves xor-ed, rotated right by the top 6 bits */
    x = g->state.hi ^ g->state.lo;
    rot = (unsigned)(g->state.hi >> 58);
    return (x >> rot) | (x << ((64u - rot) & 63u));
}

double rng_random(RngPcg64 *g) {
    return (double)(rng_pcg64_next64(g) >> 11) * (1.0 / 9007199254740992.0);
}

double rng_standard_normal(RngPcg64 *g) {
    for (;;) {
        /* 8 bits layer, 1 bit sign, 52 bits mantissa */
        uint64_t r = rng_pcg64_next64(g);
        const unsigned idx = (unsigned)(r & 0xffu);
        uint64_t rabs;
        int sign;
        double x;
        r >>= 8;
        sign = (int)(r & 0x1u);
        rabs = (r >> 1) & UINT64_C(0x000fffffffffffff);
        x = (double)rabs * wi_double[idx];
        if (sign) x = -x;
        if (rabs < ki_double[idx]) return x; /* inside the layer's rectangle: 99.3 % */
        if (idx == 0) {
            /* the tail beyond r (Marsaglia); 1 - U avoids log(0) */
            for (;;) {
                const double xx = -ziggurat_nor_inv_r * log1p(-rng_random(g));
                const double yy = -log1p(-rng_random(g));
                if (yy + yy > xx * xx)
                    return ((rabs >> 8) & 0x1u) ? -(ziggurat_nor_r + xx) : ziggurat_nor_r + xx;
            }
        } else {
            /* the wedge between the rectangle and the curve */
            if (((fi_double[idx - 1] - fi_double[idx]) * rng_random(g) + fi_double[idx]) <
                exp(-0.5 * x * x))
                return x;
        }
    }
}
