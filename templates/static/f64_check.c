/*
 * Host check of f64.h against the host's double (x86-64 SSE2: binary64, nearest-even, with
 * subnormals): add, mul, int32 conversion and the fixed-point conversion of the SIL harness,
 * over random bit patterns, operands of close exponents (cancellation, ties), operands whose
 * products under- and overflow, and every pair of a list of edge cases. Built and run by
 * tests/test_firmware.py. Usage: f64_check N SEED; prints "ops <count> mismatches <count>" and
 * the first mismatches.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "f64.h"

static uint64_t rng_state;

static uint64_t rnd(void) /* xorshift64* */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * UINT64_C(2685821657736338717);
}

static double d_of(f64 a)
{
    double d;
    memcpy(&d, &a, sizeof d);
    return d;
}

static f64 f_of(double d)
{
    f64 a;
    memcpy(&a, &d, sizeof a);
    return a;
}

/* the SIL harness's conversion (templates/sil_harness.c.j2), on the host's double */
static int32_t host_to_fixed(double x, int frac, int32_t lo, int32_t hi)
{
    const double y = ldexp(x, frac);
    double v;
    if (!(fabs(y) < 4503599627370496.0)) {
        return y > 0 ? hi : lo;
    }
    v = floor(y);
    if (y - v >= 0.5) {
        v += 1.0;
    }
    return v > (double)hi ? hi : v < (double)lo ? lo : (int32_t)v;
}

static long ops, bad;

static void report(const char *what, f64 a, f64 b, f64 got, f64 want)
{
    ++bad;
    if (bad <= 5) {
        printf("%s %016llx %016llx: got %016llx want %016llx\n", what, (unsigned long long)a, (unsigned long long)b,
               (unsigned long long)got, (unsigned long long)want);
    }
}

static int same(f64 got, f64 want)
{
    return got == want || (isnan(d_of(got)) && isnan(d_of(want)));
}

static void check_pair(f64 a, f64 b)
{
    const f64 sum = f_of(d_of(a) + d_of(b)), prod = f_of(d_of(a) * d_of(b));
    const f64 s = f64_add(a, b), p = f64_mul(a, b);
    ops += 2;
    if (!same(s, sum)) {
        report("add", a, b, s, sum);
    }
    if (!same(p, prod)) {
        report("mul", a, b, p, prod);
    }
}

static void check_fixed(f64 x, int frac)
{
    const int32_t lo = (frac & 1) ? INT32_MIN : INT16_MIN, hi = (frac & 1) ? INT32_MAX : INT16_MAX;
    const int32_t got = f64_to_fixed(x, frac, lo, hi), want = host_to_fixed(d_of(x), frac, lo, hi);
    ++ops;
    if (got != want) {
        report("to_fixed", x, (f64)frac, (f64)(uint32_t)got, (f64)(uint32_t)want);
    }
}

static void check_int(int32_t i)
{
    const f64 got = f64_from_i32(i), want = f_of((double)i);
    ++ops;
    if (got != want) {
        report("from_i32", (f64)(uint32_t)i, 0u, got, want);
    }
}

/* a random double with the biased exponent e and a random sign and significand */
static f64 with_exp(int e)
{
    return (rnd() & (F64_SIGN | F64_FRAC)) | ((uint64_t)(e & 0x7FF) << 52);
}

static const double EDGES[] = {
    0.0, -0.0, 1.0, -1.0, 0.5, 1.5, 2.0, 3.0, 4503599627370496.0, 9007199254740991.0, 9007199254740992.0,
    4.9406564584124654e-324, 2.2250738585072009e-308, 2.2250738585072014e-308, 1.7976931348623157e308,
    -1.7976931348623157e308, 1.0000000000000002, 0.99999999999999989, 0.0274, -0.1, 1e-300, 1e300,
};

int main(int argc, char **argv)
{
    const long n = argc > 1 ? atol(argv[1]) : 1000000L;
    const size_t n_edges = sizeof EDGES / sizeof EDGES[0];
    size_t i, j;
    long k;
    rng_state = argc > 2 ? (uint64_t)atoll(argv[2]) | 1u : 1u;
    for (i = 0; i < n_edges; ++i) {
        for (j = 0; j < n_edges; ++j) {
            check_pair(f_of(EDGES[i]), f_of(EDGES[j]));
        }
        check_pair(f_of(EDGES[i]), F64_INF);
        check_pair(F64_SIGN | F64_INF, f_of(EDGES[i]));
        check_pair(F64_QNAN, f_of(EDGES[i]));
    }
    check_int(0);
    check_int(INT32_MIN);
    check_int(INT32_MAX);
    for (k = 0; k < n; ++k) {
        const f64 a = rnd();
        const int e = (int)(rnd() % 2046u) + 1;
        check_pair(a, rnd());                                       /* any bit patterns */
        check_pair(with_exp(e), with_exp(e + (int)(rnd() % 5u) - 2)); /* close exponents */
        check_pair(with_exp(e), with_exp(e + (int)(rnd() % 121u) - 60));
        check_pair(with_exp(e), with_exp(2046 - e + (int)(rnd() % 9u) - 4)); /* products near 1 */
        check_pair(with_exp(e & 63), with_exp(970 - (e & 63) + (int)(rnd() % 9u) - 4)); /* underflow */
        check_pair(with_exp(1024 + (e & 1023)), with_exp(1050 - (e & 1023)));           /* overflow */
        check_pair(a & ~(uint64_t)0x7FFu, (rnd() & ~(F64_FRAC >> 12)) | (a & F64_SIGN)); /* short significands: exact results, ties */
        {
            const int frac = (int)(rnd() % 32u);
            const int32_t m = (int32_t)(uint32_t)rnd();
            check_fixed(with_exp(1023 - frac + (int)(rnd() % 64u) - 40), frac);
            check_fixed(f_of(ldexp((double)(m >> (rnd() % 20u)) + 0.5, -frac)), frac); /* exact halves */
            check_fixed(f_of(ldexp((double)(m >> (rnd() % 20u)), -frac)), frac);
            check_fixed(a, frac);
            check_int(m);
            check_int((int32_t)(m >> (rnd() % 31u)));
        }
    }
    printf("ops %ld mismatches %ld\n", ops, bad);
    return bad == 0 ? 0 : 1;
}
