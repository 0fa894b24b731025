/*
 * fsmul.c - the SS-411 firmware's single-precision multiply, in portable C.
 *
 * Under SDCC this file defines __fsmul, the function SDCC calls for every float
 * multiply (assembler name ___fsmul); linked before the SDCC library it replaces the
 * library's _fsmul module. On other compilers the same code is fsmul_c(), the host
 * build used by the tests.
 *
 * Behaviour (the same contract as asm/fsmul.asm):
 *   - normal x normal with a normal result: the IEEE-754 product, rounded to nearest,
 *     ties to even (bit-exact with IEEE hardware);
 *   - an operand with a zero exponent field (+-0 and denormals: denormals are flushed
 *     to zero on input) gives a zero with the sign of the product (sign_a ^ sign_b);
 *   - a result whose magnitude, rounded to 24 bits with an unbounded exponent, is
 *     below 2^-126 (tininess after rounding) gives a zero with the product's sign;
 *   - a result whose rounded magnitude is 2^128 or more gives +-infinity;
 *   - an operand with an all-ones exponent field (infinity, NaN) is not recognised:
 *     it is taken as 1.m x 2^128, so the result is +-infinity when the other operand's
 *     magnitude is >= 1, and otherwise a finite, meaningless value (never a NaN);
 *     0 x infinity gives a signed zero.
 *
 * How it is written for SDCC (mcs51), from the clocks of its generated code
 * (sdcc --opt-code-speed, CIP-51 timing; firmware/float/README.md has the account):
 *   - __fsmul must be __reentrant (SDCC's prototype: the second argument comes on the
 *     stack). Compiled with --fomit-frame-pointer (float/fsmul.flags) it is one LJMP
 *     to fsmul_core(), a non-reentrant leaf that takes the first argument in
 *     registers and reads the second off the stack pointer (four MOV Rn,@R1); its
 *     __data work variables (direct addressing: each byte is one MOV operand) are
 *     overlaid with the other leaf functions' by SDCC, so they cost no permanent
 *     internal RAM. No interrupt handler multiplies floats. (A second parameter of a
 *     non-reentrant function would be in PDATA, MOVX, with the medium model; two
 *     static __data copies are faster but take 8 bytes of DSEG that the firmware's
 *     overlay area does not leave.)
 *   - Only 8x8 products, which SDCC compiles to one MUL AB each (a 16-bit operand
 *     would call __mulint), and only 16-bit additions, which SDCC compiles to
 *     ADD/ADDC pairs; a 32-bit sum would cost it some 30 clocks a term.
 *   - The product is truncated as in asm/fsmul.asm: T = P >> 16 from the six byte
 *     products of weight 2^16 and up and the high bytes of a0*b1 and a1*b0. T is low
 *     by less than 3 (a0*b0 and two low bytes dropped); only when the rounding byte is
 *     within that distance of the halfway point (about 2 % of calls) the dropped part
 *     is computed exactly and the product rounded from the exact bits.
 *   - The carry out of a 16-bit column sum is read as the carry flag (CARRY_OUT: CY
 *     under SDCC, one JNB; the compare on the host).
 *   - The exponent stays in its packed position: (ea + eb - 128) x 2^7 = the top 16
 *     bits of the result less the mantissa's top byte, whose hidden bit adds the
 *     missing 1. The rounding comes before the packing, its decision in the rounding
 *     byte's bit 7 (the exact path writes its own decision there).
 */
#include <stdint.h>

#ifdef __SDCC
#define FSMUL_NAME __fsmul
#define FSMUL_REENTRANT __reentrant
#define FS_DATA __data
#define FS_IDATA __idata
#define FS_PACKED
#define MUL8(x, y) ((uint16_t)((x) * (y)))
/* The carry out of the 16-bit addition just made. SDCC 4.2 compiles `s += p` (unsigned
   16-bit) to ADD/ADDC and register moves, which leave the carry flag (PSW.7) as the sum's
   carry out, and `if (CY)` to one JNB; the portable form is the compare below. This
   depends on the generated code: the bit-exact tests over 1.1 M pairs run the compiled
   code (firmware/float/README.md). */
__sbit __at(0xD7) CY;
#define CARRY_OUT(sum, addend) CY
#else
#define CARRY_OUT(sum, addend) ((sum) < (addend))
#define FSMUL_NAME fsmul_c
#define FSMUL_REENTRANT
#define FS_DATA
#define FS_IDATA
#define FS_PACKED __attribute__((packed))
#define MUL8(x, y) ((uint16_t)((uint16_t)(x) * (uint16_t)(y)))
#endif

typedef union {
    float f;
    uint32_t u;
    uint16_t w[2];
    uint8_t b[4];
} bits32;

typedef union {
    uint16_t w;
    uint8_t b[2];
} bits16;

/* by[0..3]: T = P >> 16 (T2..T5); by[1..4]: the packed result */
typedef union {
    struct FS_PACKED { uint16_t w01, w23; } a;
    struct FS_PACKED { uint8_t t2; uint16_t w12, w34; } b;
    struct FS_PACKED { uint32_t u; } c;
    struct FS_PACKED { uint8_t t2; float f; } d;
    uint8_t by[5];
} acc_t;

#ifdef __SDCC
__sfr __at(0x81) SP;
/* This file is compiled with --fomit-frame-pointer (float/fsmul.flags): __fsmul then
   has no _bp frame and its call of fsmul_core() becomes one LJMP (SDCC's peephole
   rule for LCALL + RET), so at fsmul_core()'s entry SP points at the caller's return
   address and the stacked second argument lies right below it, at SP-5 .. SP-2 */
#define FSMUL_B_AT ((FS_IDATA const uint32_t *)(uint8_t)(SP - 5))
#define FSMUL_CORE_ARGS float fa
#else
#define FSMUL_CORE_ARGS float fa, float fb
#endif

static float fsmul_core(FSMUL_CORE_ARGS)
{
    FS_DATA bits32 fs_a, fs_b;
    FS_DATA acc_t t;
    FS_DATA bits16 ex;
    uint16_t s, p;
    fs_a.f = fa;
#ifdef __SDCC
    fs_b.u = *FSMUL_B_AT;
#else
    fs_b.f = fb;
#endif
    p = fs_a.w[1] & 0x7F80;
    if (!p) goto zero;
    s = fs_b.w[1] & 0x7F80;
    if (s) goto nonzero;
    /* here, not at the end: the first test is then one JZ not taken */
zero:
    fs_a.b[3] = (fs_a.b[3] ^ fs_b.b[3]) & 0x80;
    fs_a.b[0] = 0;
    fs_a.b[1] = 0;
    fs_a.b[2] = 0;
    return fs_a.f;
nonzero:
    ex.w = p + s - 0x4000;
    fs_a.b[2] |= 0x80;
    fs_b.b[2] |= 0x80;
    /* T = P >> 16 less the dropped low part (< 3 units) */
    s = (uint8_t)(MUL8(fs_a.b[0], fs_b.b[1]) >> 8);
    s += (uint8_t)(MUL8(fs_a.b[1], fs_b.b[0]) >> 8);
    s += MUL8(fs_a.b[0], fs_b.b[2]);
    t.a.w23 = MUL8(fs_a.b[2], fs_b.b[2]);
    p = MUL8(fs_a.b[1], fs_b.b[1]);
    s += p;
    if (CARRY_OUT(s, p)) if (++t.by[2] == 0) t.by[3]++;
    p = MUL8(fs_a.b[2], fs_b.b[0]);
    s += p;
    if (CARRY_OUT(s, p)) if (++t.by[2] == 0) t.by[3]++;
    t.a.w01 = s;
    s = MUL8(fs_a.b[1], fs_b.b[2]);
    p = MUL8(fs_a.b[2], fs_b.b[1]);
    s += p;
    if (CARRY_OUT(s, p)) t.by[3]++;
    t.b.w12 += s;
    if (CARRY_OUT(t.b.w12, s)) t.by[3]++;
    /* the mantissa t.by[3..1] one unit up; 1.111..1 becomes 1.0 with the exponent one
       up (a macro, not a function: each case keeps its own straight-line code) */
#define ROUND_UP()                                                        \
    do {                                                                  \
        if (++t.by[1] == 0 && ++t.by[2] == 0 && ++t.by[3] == 0) {         \
            t.by[3] = 0x80;                                               \
            ex.w += 0x80;                                                 \
        }                                                                 \
    } while (0)
    /* normalise and round: mantissa t.by[3..1], rounding byte t.by[0] (the shifted one
       for a product below 2); T is low by less than 3 units, so a rounding byte within
       3 below the halfway point, or at it, takes the exact path. A rounding carry out
       of the mantissa (1.111..1 rounded up) makes it 1.0 with the exponent one up. Then
       pack: t.by[4]:t.by[3] = ex + 2^7 n + the mantissa's top byte, whose hidden bit
       adds the exponent's missing 1 (ex's low byte is 0 or 0x80) */
    if (t.by[3] & 0x80) {
        if (t.by[0] & 0x80) {
            if (t.by[0] == 0x80) goto exact;
            ROUND_UP();
        } else if (t.by[0] >= 0x7D) goto exact;
        /* (t.by[3] & 0x7F) | ex.b[0]: bit 7 is the hidden bit, ex.b[0] is 0 or 0x80 */
        t.by[3] ^= (uint8_t)(ex.b[0] ^ 0x80);
        /* result exponents 2..253 are normal; the sign goes in with the top byte */
        if (ex.b[1] >= 0x7E) {
            t.by[4] = ex.b[1] + 1;
            goto range;
        }
        t.by[4] = (uint8_t)(ex.b[1] + 1) | ((fs_a.b[3] ^ fs_b.b[3]) & 0x80);
        return t.d.f;
    }
    /* a product below 2: the shifted rounding byte's window is 0x7A .. 0x80 */
    t.c.u <<= 1;
    if (t.by[0] & 0x80) {
        if (t.by[0] == 0x80) goto exact_shifted;
        ROUND_UP();
    } else if (t.by[0] >= 0x7A) goto exact_shifted;
    /* result exponents 2..253 are normal */
    if ((uint8_t)(ex.b[1] - 1) >= 0x7D) {
        t.by[4] = ex.b[1];
        if (ex.b[0]) {
            t.by[3] &= 0x7F;
            t.by[4]++;
        }
        goto range;
    }
    t.by[4] = ex.b[1] | ((fs_a.b[3] ^ fs_b.b[3]) & 0x80);
    if (ex.b[0]) {
        t.by[3] &= 0x7F;
        t.by[4]++;
    }
    return t.d.f;
exact_shifted:
    t.c.u >>= 1; /* back to T: the bit shifted out was 0 (a product below 2) */
exact:
    {
        FS_DATA uint8_t st;
        p = MUL8(fs_a.b[0], fs_b.b[0]);
        st = (uint8_t)p;
        s = (uint8_t)(p >> 8);
        s += (uint8_t)MUL8(fs_a.b[0], fs_b.b[1]);
        s += (uint8_t)MUL8(fs_a.b[1], fs_b.b[0]);
        st |= (uint8_t)s;
        t.by[0] += (uint8_t)(s >> 8);
        if (!(t.by[3] & 0x80)) {
            t.c.u <<= 1;
        } else {
            ex.w += 0x80;
        }
        t.b.w34 = ex.w + t.by[3];
        /* the rounding decision into t.by[0]'s bit 7 */
        if ((t.by[0] & 0x80) && !st && !(t.by[0] & 0x7F) && !(t.by[1] & 1)) t.by[0] = 0;
    }
    /* the range ends: t.b.w34 = E x 2^7 + the mantissa's 7 top bits, modulo 2^16; E is
       -125 .. 385, so 0xC100 and up is an underflow, 0x7F80 .. 0xC0FF an overflow */
    if (t.by[0] & 0x80) {
        if (++t.by[1] == 0 && ++t.by[2] == 0) t.b.w34++;
    }
range:
    if ((uint16_t)(t.b.w34 - 0x80) < 0x7F00) {
        t.by[4] |= (fs_a.b[3] ^ fs_b.b[3]) & 0x80;
        return t.d.f;
    }
    if ((uint16_t)(t.b.w34 - 0x7F80) < 0x4180) {
        fs_b.b[3] = (fs_a.b[3] ^ fs_b.b[3]) & 0x80;
        fs_a.u = 0x7F800000;
        fs_a.b[3] |= fs_b.b[3];
        return fs_a.f;
    }
    goto zero;
}

float FSMUL_NAME(float fa, float fb) FSMUL_REENTRANT
{
#ifdef __SDCC
    (void)fb;
    return fsmul_core(fa);
#else
    return fsmul_core(fa, fb);
#endif
}
