/* numpy's random numbers in C, bit for bit (numpy >= 1.26): SeedSequence, PCG64 seeded from
 * it, its 64-bit output, Generator.random() and Generator.standard_normal().
 *
 *   RngPcg64 g;
 *   const uint64_t entropy[2] = {seed, channel};
 *   rng_pcg64_seed(&g, entropy, 2);   // np.random.PCG64(np.random.SeedSequence([seed, channel]))
 *   double u = rng_random(&g);        // Generator(bit_generator).random()
 *   double n = rng_standard_normal(&g);   // Generator(bit_generator).standard_normal()
 *
 * The 128-bit LCG runs on two uint64 halves (no __int128), so it is portable C99. The state is
 * plain data: copy it with memcpy or assignment. In numpy's terms, bit_generator.state is
 * {"state": {"state": hi * 2**64 + lo of .state, "inc": the same of .inc},
 *  "has_uint32": 0, "uinteger": 0} (random() and standard_normal() never use the 32-bit
 * buffer, so it is not kept). */
#ifndef REMUS_RNG_H
#define REMUS_RNG_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    uint64_t hi, lo;
} RngU128;

typedef struct {
    RngU128 state; /* the LCG state */
    RngU128 inc;   /* the LCG increment (odd) */
} RngPcg64;

#define RNG_POOL_SIZE 4

/* SeedSequence(entropy).pool: entropy is the list of non-negative integers
 * [entropy[0], ..., entropy[n - 1]] (n = 1: the same as SeedSequence(entropy[0])), each
 * taken as its little-endian 32-bit words (0 is one word 0). No spawn key. */
void rng_seed_sequence_pool(const uint64_t *entropy, size_t n, uint32_t pool[RNG_POOL_SIZE]);

/* SeedSequence.generate_state(n_words, np.uint64) from the pool. */
void rng_seed_sequence_generate_state64(const uint32_t pool[RNG_POOL_SIZE], uint64_t *out,
                                        size_t n_words);

/* np.random.PCG64(seed): seed[0..1] the initial state (high, low), seed[2..3] the
 * stream (high, low), as numpy's pcg64_set_seed with generate_state(4, np.uint64). */
void rng_pcg64_set_seed(RngPcg64 *g, const uint64_t seed[4]);

/* np.random.PCG64(np.random.SeedSequence(entropy list)), see rng_seed_sequence_pool. */
void rng_pcg64_seed(RngPcg64 *g, const uint64_t *entropy, size_t n);

/* bit_generator.random_raw(): the next 64-bit output (XSL-RR of the stepped state). */
uint64_t rng_pcg64_next64(RngPcg64 *g);

/* Generator.random(): the top 53 bits of the next output over 2^53, in [0, 1). */
double rng_random(RngPcg64 *g);

/* Generator.standard_normal(): numpy's 256-layer ziggurat (tables ki/wi/fi_double, the
 * exponential tail beyond r for layer 0, the wedge test with exp otherwise). */
double rng_standard_normal(RngPcg64 *g);

#endif
