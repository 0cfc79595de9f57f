/*
 * f64.h (templates/static/f64.h, copied verbatim): IEEE 754 binary64 arithmetic on
 * uint64_t, for the ATmega328P example firmware, whose
 * compiler (avr-gcc 5.4) makes `double` a 32-bit float. The plant model of the example must do
 * the SIL harness's double operations bit for bit, so it uses these instead: add, multiply,
 * the exact conversion of an int32 and the conversion to a fixed-point integer the harness
 * makes (sil_to_q). Rounding is to nearest, ties to even, as on the host. Subnormals, zeros of
 * either sign and infinities are handled as IEEE 754 says; a NaN result is a quiet NaN (its
 * payload is not that of the host, and the plant model never forms one). No exception flags.
 * The algorithms are those of Berkeley SoftFloat 3 (J. Hauser), on a significand with its
 * leading bit at bit 62 and 10 rounding bits. tests/test_firmware.py compares every function
 * with the host's double over millions of operands.
 */
#ifndef CTRLGEN_F64_H
#define CTRLGEN_F64_H

#include <stdint.h>

typedef uint64_t f64;

#define F64_SIGN UINT64_C(0x8000000000000000)
#define F64_INF UINT64_C(0x7FF0000000000000)
#define F64_QNAN UINT64_C(0x7FF8000000000000)
#define F64_FRAC UINT64_C(0x000FFFFFFFFFFFFF)
#define F64_HIDDEN UINT64_C(0x0010000000000000)
#define F64_ONE UINT64_C(0x3FF0000000000000)

static int f64_exp(f64 a)
{
    return (int)((a >> 52) & 0x7FFu);
}

static int f64_clz(uint64_t a) /* leading zeros of a != 0; in 32-bit halves (cheaper on 8-bit cores) */
{
    uint32_t w = (uint32_t)(a >> 32);
    int n = 0;
    if (w == 0u) {
        n = 32;
        w = (uint32_t)a;
    }
    if ((w >> 16) == 0u) {
        n += 16;
        w <<= 16;
    }
    if ((w >> 24) == 0u) {
        n += 8;
        w <<= 8;
    }
    while ((w & UINT32_C(0x80000000)) == 0u) {
        ++n;
        w <<= 1;
    }
    return n;
}

/* a >> dist with every bit shifted out ORed into bit 0 (dist >= 1) */
static uint64_t f64_jam(uint64_t a, int dist)
{
    if (dist >= 63) {
        return a != 0u ? 1u : 0u;
    }
    return (a >> dist) | ((a << (64 - dist)) != 0u ? 1u : 0u);
}

static int f64_is_nan(f64 a)
{
    return (a << 1) > (F64_INF << 1);
}

static f64 f64_nan(f64 a, f64 b)
{
    return (f64_is_nan(a) ? a : b) | F64_QNAN;
}

/* sig: leading bit at 62 (or lower for a subnormal result); exp: the biased exponent minus 1 */
static f64 f64_round_pack(uint64_t sign, int exp, uint64_t sig)
{
    unsigned round_bits = (unsigned)(sig & 0x3FFu);
    if (exp < 0) {
        sig = f64_jam(sig, -exp);
        exp = 0;
        round_bits = (unsigned)(sig & 0x3FFu);
    } else if (exp > 0x7FD || (exp == 0x7FD && sig + 0x200u >= F64_SIGN)) {
        return sign | F64_INF;
    }
    sig = (sig + 0x200u) >> 10;
    if (round_bits == 0x200u) {
        sig &= ~(uint64_t)1u; /* a tie: to even */
    }
    if (sig == 0u) {
        exp = 0;
    }
    return sign + ((uint64_t)exp << 52) + sig; /* the leading bit carries into the exponent */
}

static f64 f64_norm_round_pack(uint64_t sign, int exp, uint64_t sig)
{
    const int shift = f64_clz(sig) - 1;
    return f64_round_pack(sign, exp - shift, sig << shift);
}

static f64 f64_add_mags(f64 a, f64 b, uint64_t sign)
{
    int ea = f64_exp(a), eb = f64_exp(b), ez;
    uint64_t sa = a & F64_FRAC, sb = b & F64_FRAC, sz;
    const int diff = ea - eb;
    if (diff == 0) {
        if (ea == 0) {
            return a + sb; /* both subnormal: exact, a carry makes it normal */
        }
        if (ea == 0x7FF) {
            return (sa | sb) != 0u ? f64_nan(a, b) : a;
        }
        return f64_round_pack(sign, ea, (UINT64_C(0x0020000000000000) + sa + sb) << 9);
    }
    sa <<= 9;
    sb <<= 9;
    if (diff < 0) {
        if (eb == 0x7FF) {
            return sb != 0u ? f64_nan(a, b) : sign | F64_INF;
        }
        ez = eb;
        sa = ea != 0 ? sa + UINT64_C(0x2000000000000000) : sa << 1;
        sa = f64_jam(sa, -diff);
    } else {
        if (ea == 0x7FF) {
            return sa != 0u ? f64_nan(a, b) : a;
        }
        ez = ea;
        sb = eb != 0 ? sb + UINT64_C(0x2000000000000000) : sb << 1;
        sb = f64_jam(sb, diff);
    }
    sz = UINT64_C(0x2000000000000000) + sa + sb;
    if (sz < UINT64_C(0x4000000000000000)) {
        --ez;
        sz <<= 1;
    }
    return f64_round_pack(sign, ez, sz);
}

static f64 f64_sub_mags(f64 a, f64 b, uint64_t sign)
{
    int ea = f64_exp(a), eb = f64_exp(b), shift;
    uint64_t sa = a & F64_FRAC, sb = b & F64_FRAC, sz;
    const int diff = ea - eb;
    if (diff == 0) {
        if (ea == 0x7FF) {
            return (sa | sb) != 0u ? f64_nan(a, b) : F64_SIGN | F64_QNAN; /* inf - inf */
        }
        if (sa == sb) {
            return 0u; /* x - x = +0 when rounding to nearest */
        }
        if (ea != 0) {
            --ea;
        }
        if (sa < sb) {
            sign ^= F64_SIGN;
            sz = sb - sa;
        } else {
            sz = sa - sb;
        }
        shift = f64_clz(sz) - 11;
        if (ea - shift < 0) {
            shift = ea; /* a subnormal result */
        }
        return sign + ((uint64_t)(ea - shift) << 52) + (sz << shift); /* exact */
    }
    sa <<= 10;
    sb <<= 10;
    if (diff < 0) {
        sign ^= F64_SIGN;
        if (eb == 0x7FF) {
            return sb != 0u ? f64_nan(a, b) : sign | F64_INF;
        }
        sa = f64_jam(sa + (ea != 0 ? UINT64_C(0x4000000000000000) : sa), -diff);
        sz = (sb | UINT64_C(0x4000000000000000)) - sa;
        return f64_norm_round_pack(sign, eb - 1, sz);
    }
    if (ea == 0x7FF) {
        return sa != 0u ? f64_nan(a, b) : a;
    }
    sb = f64_jam(sb + (eb != 0 ? UINT64_C(0x4000000000000000) : sb), diff);
    sz = (sa | UINT64_C(0x4000000000000000)) - sb;
    return f64_norm_round_pack(sign, ea - 1, sz);
}

/* a + b, correctly rounded */
static f64 f64_add(f64 a, f64 b)
{
    const uint64_t sign = a & F64_SIGN;
    if ((b << 1) == 0u && !f64_is_nan(a)) { /* exact shortcuts: x + 0 = x, and -0 only from -0 + -0 */
        return (a << 1) == 0u ? (a & b) : a;
    }
    if ((a << 1) == 0u && !f64_is_nan(b)) {
        return b;
    }
    return ((a ^ b) & F64_SIGN) != 0u ? f64_sub_mags(a, b, sign) : f64_add_mags(a, b, sign);
}

/* the high 64 bits of a b, with the low 64 ORed into bit 0: schoolbook on 16-bit digits, whose
   products an 8-bit core forms in a few multiplies (a 64-bit product costs it a library call) */
static void f64_digits(uint64_t a, uint16_t d[4])
{
    const uint32_t lo = (uint32_t)a, hi = (uint32_t)(a >> 32);
    d[0] = (uint16_t)lo;
    d[1] = (uint16_t)(lo >> 16);
    d[2] = (uint16_t)hi;
    d[3] = (uint16_t)(hi >> 16);
}

static uint64_t f64_mul_hi(uint64_t a, uint64_t b)
{
    uint16_t x[4], y[4], z[8] = {0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u};
    unsigned i, j;
    f64_digits(a, x);
    f64_digits(b, y);
    for (i = 0u; i < 4u; ++i) {
        uint32_t acc = 0u; /* digit product + digit + carry < 2^32 */
        for (j = 0u; j < 4u; ++j) {
            acc += (uint32_t)x[i] * y[j] + z[i + j];
            z[i + j] = (uint16_t)acc;
            acc >>= 16;
        }
        z[i + 4u] = (uint16_t)acc;
    }
    return ((uint64_t)(((uint32_t)z[7] << 16) | z[6]) << 32) | ((uint32_t)z[5] << 16) | z[4] |
           ((z[0] | z[1] | z[2] | z[3]) != 0u ? 1u : 0u);
}

/* a subnormal's significand moved up to the hidden bit; returns its exponent */
static int f64_normalize(uint64_t *sig)
{
    const int shift = f64_clz(*sig) - 11;
    *sig <<= shift;
    return 1 - shift;
}

/* a b, correctly rounded */
static f64 f64_mul(f64 a, f64 b)
{
    const uint64_t sign = (a ^ b) & F64_SIGN;
    int ea = f64_exp(a), eb = f64_exp(b), ez;
    uint64_t sa = a & F64_FRAC, sb = b & F64_FRAC, sz;
    if (ea == 0x7FF || eb == 0x7FF) {
        if ((ea == 0x7FF && sa != 0u) || (eb == 0x7FF && sb != 0u)) {
            return f64_nan(a, b);
        }
        if ((ea == 0 && sa == 0u) || (eb == 0 && sb == 0u)) {
            return F64_SIGN | F64_QNAN; /* inf 0 */
        }
        return sign | F64_INF;
    }
    if ((ea == 0 && sa == 0u) || (eb == 0 && sb == 0u)) {
        return sign;
    }
    if ((b << 1) == (F64_ONE << 1)) { /* exact shortcuts: x 1 = x */
        return a ^ (b & F64_SIGN);
    }
    if ((a << 1) == (F64_ONE << 1)) {
        return b ^ (a & F64_SIGN);
    }
    if (ea == 0) {
        ea = f64_normalize(&sa);
    }
    if (eb == 0) {
        eb = f64_normalize(&sb);
    }
    ez = ea + eb - 0x3FF;
    sz = f64_mul_hi((sa | F64_HIDDEN) << 10, (sb | F64_HIDDEN) << 11);
    if (sz < UINT64_C(0x4000000000000000)) {
        --ez;
        sz <<= 1;
    }
    return f64_round_pack(sign, ez, sz);
}

/* (double)i, exact */
static f64 f64_from_i32(int32_t i)
{
    const uint64_t sign = i < 0 ? F64_SIGN : 0u;
    const uint64_t m = i < 0 ? 0u - (uint64_t)(int64_t)i : (uint64_t)i;
    int shift;
    if (m == 0u) {
        return 0u;
    }
    shift = f64_clz(m) - 11;
    return sign + ((uint64_t)(1074 - shift) << 52) + (m << shift);
}

/* floor(x 2^frac + 1/2) clamped to [lo, hi] (nearest, halves up): the SIL harness's
   sil_to_q for 0 <= frac <= 62; a NaN gives lo */
static int32_t f64_to_fixed(f64 x, int frac, int32_t lo, int32_t hi)
{
    const int e = f64_exp(x);
    const int negative = (x & F64_SIGN) != 0u;
    uint64_t m = x & F64_FRAC;
    int64_t v;
    int shift; /* |x| 2^frac = m 2^shift */
    if (e == 0x7FF) {
        return (m != 0u || negative) ? lo : hi;
    }
    if (e != 0) {
        m |= F64_HIDDEN;
    }
    shift = (e == 0 ? 1 : e) - 1075 + frac;
    if (m == 0u || shift <= -54) {
        return 0; /* |x 2^frac| < 1/2, or exactly -1/2 */
    }
    if (shift >= 0) {
        if (shift >= 31 || m >= UINT64_C(0x80000000)) {
            return negative ? lo : hi; /* |x 2^frac| >= 2^31 */
        }
        v = (int64_t)(m << shift);
        v = negative ? -v : v;
    } else if (!negative) {
        v = (int64_t)((m + (UINT64_C(1) << (-shift - 1))) >> -shift);
    } else {
        /* floor((2^(n-1) - m) / 2^n), n = -shift, as -ceil((m - 2^(n-1)) / 2^n) */
        const uint64_t half = UINT64_C(1) << (-shift - 1);
        v = m <= half ? 0 : -(int64_t)((m - half + (UINT64_C(1) << -shift) - 1u) >> -shift);
    }
    return v < lo ? lo : v > hi ? hi : (int32_t)v;
}

#endif
