;------------------------------------------------------------------------------
; fsmul.asm - IEEE-754 single-precision multiply for the SS-411 firmware on the
; C8051F411 (CIP-51 core): a drop-in replacement for SDCC 4.2's ___fsmul, the
; routine SDCC calls for every float multiply. Link fsmul.rel before the SDCC
; libraries; the library's _fsmul module is then never pulled in.
;
; CALLING CONVENTION (SDCC 4.2, mcs51; SDCC declares its float helpers __reentrant)
;   float __fsmul(float a, float b)
;   a       in DPL (bits 7..0), DPH (15..8), B (23..16), A (31..24)
;   b       pushed by the caller before the LCALL, low byte first: at entry
;           SP-5 = bits 7..0, SP-4 = 15..8, SP-3 = 23..16, SP-2 = 31..24 (SP-1 and
;           SP hold the return address). The caller drops it after the return
;           (SP -= 4); this routine only reads it.
;   result  in DPL, DPH, B, A, like a.
;   Clobbers A, B, DPTR, R0-R7 of the current bank and the PSW flags CY, AC, OV, F0,
;   F1, P (SDCC saves whatever it needs across the call); keeps RS1:RS0. No static
;   memory and only Rn/@R0 register access: reentrant and register-bank independent.
;   Stack: at most 6 bytes above the return address (the rare paths only).
;
; BEHAVIOUR (the model is reference() in tests/firmware/fsmul_rig.h)
;   - Normal x normal with a normal result: the IEEE-754 product, rounded to
;     nearest, ties to even: bit-exact with IEEE hardware.
;   - An operand with a zero exponent field, i.e. +-0 or a denormal (denormals
;     are flushed to zero on input): a zero with the product's sign (sa ^ sb).
;   - Underflow: a product whose magnitude, rounded to 24 bits with an unbounded
;     exponent, is below 2^-126 ("tininess after rounding") gives a zero with the
;     product's sign. (IEEE with gradual underflow would give a denormal; for exact
;     products in [2^-126 - 2^-150, 2^-126 - 2^-151) it gives 2^-126, this gives 0.)
;   - Overflow: a rounded magnitude of 2^128 or more gives +-infinity (as IEEE
;     round-to-nearest does).
;   - Infinity and NaN operands are not recognised (garbage in): an exponent field
;     of 255 is taken as an ordinary exponent, the operand as 1.m x 2^128. The
;     result is +-infinity when the other operand's magnitude is >= 1, otherwise a
;     finite value of no meaning (inf x 0.5 = 2^127); NaN is never produced, and
;     0 x inf or 0 x NaN gives a signed zero.
;
; ALGORITHM
;   Mantissas ma = a2:a1:a0 and mb = b2:b1:b0 (24 bits, hidden bit set). The exact
;   48-bit product is P = sum of a_i*b_j * 2^(8(i+j)). The fast path adds the 8
;   byte products with i+j >= 1 but only the high byte of a0*b1 and a1*b0, and
;   drops a0*b0: T = T5:T4:T3:T2 (P's bits 47..16) then satisfies
;       T*2^16 <= P < T*2^16 + D,  D = a0b0 + 256(lo(a0b1) + lo(a1b0)) < 3*2^16.
;   With P >= 2^47 ("normalised": T5 bit 7 set) the mantissa is T5:T4:T3 and T2
;   holds the rounding bits: the rounded result is that of T unless T2 is within D
;   below the halfway point, T2 in [0x7E, 0x80]. Otherwise (P < 2^47) the
;   mantissa is T shifted left by one and 2*T2 (bits 22..15) must avoid
;   [0x7A, 0x80]. In those windows (about 2 % of calls) the routine computes D
;   exactly (three more MUL AB) and rounds from the exact low bits, ties to even.
;   Exponent: with X = ea + eb, the result exponent is X - 127 (+1 if normalised,
;   +1 more if rounding carries out of the mantissa). The fast path requires X in
;   [128, 379], so that every outcome is in [1, 254]; outside it, X <= 125 is an
;   underflow, X >= 382 an overflow, and the four boundary sums run the same
;   multiply with a neutral exponent and fix the exponent afterwards. The fast
;   path keeps X mod 256 and adds the bias (129, +1 if normalised) when it packs:
;   the checks then cost no arithmetic below 256 (one JNB) and one ADD above.
;
; TIMING (SYSCLK cycles, CIP-51 Table 10.1, LCALL and RET included; measured by
;   tests/firmware/fsmul_test.cpp and bench/fsmul_bench.cpp)
;   Normal operands: 185 (product >= 2, rounded down) to 290, mean 196.4 on operands
;   within 2^+-24 of 1, 196.8 on uniform random normal operands; +6 or +7 to round
;   up, +11 when the product is below 2, +5 when ea + eb >= 256, about +60 for the
;   ~2 % of calls that compute the low part exactly. +-0 operand: 33 (a) or 55 (b).
;   The 8 MUL AB cost 32; with their operand loads and the additions, 108; the
;   unpacking, sign and exponent checks 42, rounding and packing 24 to 42, the
;   call 11. SDCC 4.2's library routine takes 300 on the same operands (and is not
;   correctly rounded). Code size: 453 bytes.
;
; REGISTERS IN THE FAST PATH (the product bytes move between registers: see mac)
;   r0  pointer to b1 / b0 on the stack     r5  X mod 256 (exponent X - 127 + 1
;                                               or + 0 is r5 + 130 or r5 + 129)
;   r1  b2 with the hidden bit (b2m)        r6  a2 with the hidden bit (a2m)
;   r4  a0, r7 a1 (until a sum needs them)  DPL a0, DPH a1 (until the result)
;   r2, r3 and the freed registers: the running sums T2..T5 (product bits 23..16,
;   31..24, 39..32, 47..40)                 F0 (PSW.5) sign of the result
;------------------------------------------------------------------------------
	.module	fsmul
	.globl	___fsmul

	.area	CSEG	(CODE)

; The rare paths come first, so the prologue's short branches reach them.

; a is +-0 or denormal: A = 0, C = sign of a; the sign of b is bit 7 of SP-2.
a_zero:
	mov	b, a
	mov	dpl, a
	mov	dph, a
	rrc	a			; A = sa << 7
	mov	r0, sp
	dec	r0
	dec	r0
	xrl	a, @r0			; bit 7 = sa ^ sb
	anl	a, #0x80
	ret

; b is +-0 or denormal: C = sign of b, F0 = sign of a.
b_zero:
	jnb	psw.5, ret_zero_c
	cpl	c
; Returns a zero with the sign in C.
ret_zero_c:
	clr	a
	mov	b, a
	mov	dpl, a
	mov	dph, a
	rrc	a
	ret

; X < 128, A = X: X <= 125 underflows whatever the mantissas; X = 126, 127
; may round up to a normal result.
exp_lo_slow:
	add	a, #0x82
	jnc	uflow
	dec	a			; Z = X - 127 = -1 (X = 126) or 0 (X = 127)
	clr	psw.1			; F1 = 0: the low boundary
	sjmp	edge
; X = ea + eb >= 256, A = X - 256: the fast path needs X <= 379.
exp_hi:
	add	a, #0x84		; C = (X >= 380)
	jnc	exp_ok
; X >= 380, A = X - 380: X >= 382 overflows; X = 380, 381 may round to a normal.
	add	a, #0xfe
	jc	oflow
	dec	a			; Z = 253 or 254
	setb	psw.1			; F1 = 1: the high boundary
; Boundary exponent: run the multiply as a subroutine with a neutral exponent
; (the result's exponent field 128 + k) and a positive sign, then rebuild the
; exponent from what normalisation and rounding made of it.
edge:
	push	acc			; the true Z
	push	psw			; the true sign (F0) and the boundary (F1)
	clr	psw.5
	mov	r5, #0xff		; r5 + 129 = 128
	dec	r0
	dec	r0			; -> b1, as the prologue leaves it
	lcall	mac
	mov	c, b.7
	rlc	a			; the exponent field it produced: 128 + k
	add	a, #0x80		; k = normalisation + rounding carry, 0..2
	mov	r6, a
	pop	psw
	pop	acc
	add	a, r6			; true exponent, modulo 256
	jz	edge_bad
	cjne	a, #0xff, edge_ok
edge_bad:				; exponent 0 or -1 (low), 255 or 256 (high)
	jb	psw.1, oflow
uflow:
	mov	c, psw.5
	sjmp	ret_zero_c
oflow:					; +-infinity
	mov	c, psw.5
	mov	a, #0xfe
	rrc	a
	mov	b, #0x80
	mov	dpl, #0
	mov	dph, #0
	ret
edge_ok:
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret

;------------------------------------------------------------------------------
___fsmul:
	; a: A = s e7..e1, B = e0 m22..m16
	mov	c, b.7
	rlc	a			; A = ea, C = sa
	jz	a_zero
	mov	psw.5, c		; F0 = sa
	setb	b.7			; hidden bit
	mov	r6, b			; a2m
	mov	r5, a			; ea
	; b on the stack
	mov	a, sp
	add	a, #0xfd
	mov	r0, a			; -> b2
	setb	c
	mov	a, @r0
	rlc	a			; C = eb bit 0; A = b2 << 1 | 1
	rr	a			; A = b2 | 0x80
	mov	r1, a			; b2m
	inc	r0			; -> b3
	mov	a, @r0
	rlc	a			; A = eb, C = sb
	jz	b_zero
	jnc	00001$
	cpl	psw.5			; F0 = sa ^ sb
00001$:
	; X = ea + eb in 9 bits; fast path iff X in [128, 379]. r5 keeps X mod 256:
	; the result's exponent X - 127 + (normalisation) is r5 + 129 (+1) mod 256.
	add	a, r5
	mov	r5, a
	jc	exp_hi
	jnb	acc.7, exp_lo_slow	; X < 128
exp_ok:
	dec	r0
	dec	r0			; -> b1

; The 8 byte products, low columns first; each comment gives where the product's
; low and high bytes go and where its carry is caught. A product is added into
; (Tk, Tk+1) as "add a,Tk / xch a,Tk+1 / addc a,b / mov Tk,a", which swaps the two
; registers' roles: the [Tn = rm] notes track where each byte lives.
mac:
	mov	r7, dph			; a1 and a0 in registers, until the
	mov	r4, dpl			; running sums need them
	; 1. a0*b1: high byte -> T2					[T2 = r2]
	mov	a, r4
	mov	b, @r0
	mul	ab
	mov	r2, b
	; 2. a1*b0: high byte -> T2, carry -> T3 (new)			[T3 = r4]
	dec	r0			; -> b0
	mov	a, r7
	mov	b, @r0
	mul	ab
	mov	a, r1
	xch	a, b			; A = high byte, B = b2m for 3
	add	a, r2
	mov	r2, a
	clr	a
	rlc	a
	xch	a, r4			; T3 into r4, A = a0 for 3
	; 3. a0*b2 -> T2, T3 (T3:T2 stays below 2^16)		[T2 = r4, T3 = r2]
	mul	ab
	add	a, r2
	xch	a, r4
	addc	a, b
	mov	r2, a
	; 4. a2*b0 -> T2, T3, carry -> T4 (new)		[T2 = r2, T3 = r4, T4 = r3]
	mov	a, r6
	mov	b, @r0
	mul	ab
	add	a, r4
	xch	a, r2
	addc	a, b
	mov	r4, a
	clr	a
	rlc	a
	mov	r3, a
	; 5. a1*b1 -> T2 (final), T3, carry -> T4; B = b2m for 6	[T4 = r7]
	inc	r0			; -> b1
	mov	a, r7
	mov	b, @r0
	mul	ab
	add	a, r2
	mov	r2, a
	mov	a, r1
	xch	a, b
	addc	a, r4
	mov	r4, a
	clr	a
	addc	a, r3
	xch	a, r7			; T4 into r7, A = a1 for 6
	; 6. a1*b2 -> T3, T4, carry -> T5 (new)		[T3 = r7, T4 = r4, T5 = r3]
	mul	ab
	add	a, r4
	xch	a, r7
	addc	a, b
	mov	r4, a
	clr	a
	rlc	a
	mov	r3, a
	; 7. a2*b1 -> T3 (final), T4, carry -> T5; B = b2m for 8	[T3 = r1, T5 = r6]
	mov	a, r6
	mov	b, @r0
	mul	ab
	add	a, r7
	xch	a, r1			; T3 into r1, A = b2m
	xch	a, b
	addc	a, r4
	mov	r4, a
	clr	a
	addc	a, r3
	xch	a, r6			; T5 into r6, A = a2m for 8
	; 8. a2*b2 -> T4, T5: the sum is P >> 16 < 2^32, no carry out	[T4 = r6, T5 = r4]
	mul	ab
	add	a, r4
	xch	a, r6
	addc	a, b
	mov	r4, a
	; product bits 47..16: T5:T4:T3:T2 = r4:r6:r1:r2, A = T5

; Normalised (T5 bit 7 set): mantissa T5:T4:T3, exponent X - 126, T2 the rounding
; byte. Up iff T2 >= 0x81, unless T2 in [0x7E, 0x81] (then decided exactly).
	jnb	acc.7, unnorm
	mov	a, r2
	add	a, #0x82		; C = (T2 >= 0x7E)
	jnc	n_down
	anl	a, #0xfc
	jz	amb_n
n_up:					; mantissa + 1: T3 + 1, the carry out of it is rare
	mov	a, r1
	inc	a
	mov	dpl, a
	jz	n_carry
	mov	dph, r6
	mov	b, r4
; Pack, normalised: exponent E = r5 + 130; A = sign | E >> 1, B bit 7 = E bit 0
; (over the hidden bit).
packn:
	mov	a, r5
	add	a, #0x82
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret
n_down:
	mov	dpl, r1
	mov	dph, r6
	mov	b, r4
	mov	a, r5
	add	a, #0x82
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret
n_carry:				; T3 + 1 wrapped: carry into T4 and maybe T5
	mov	b, r4
	mov	a, r6
	inc	a
	mov	dph, a
	jnz	packn
	inc	b
	mov	a, b
	jnz	packn
	mov	b, #0x80		; 0xFFFFFF + 1 = 1.0 x 2^(E + 1); the fast
	inc	r5			; path's E is at most 253 here
	sjmp	packn
up_dph0:				; DPH = 0 after the increment: wrapped iff DPL = 0
	mov	a, dpl
	jnz	packu
	inc	b
	mov	a, b
	jnz	packu
	mov	b, #0x80		; 0xFFFFFF + 1: the exponent of the normalised case
	sjmp	packn

; Ambiguous, normalised: P[23:16] = T2 + (D >> 16); round bit its bit 7, sticky
; its bits 6..0 or D's low 16 bits, ties to even on T3 bit 0.
amb_n:
	lcall	lowpart
	mov	a, r2
	add	a, r3			; T2 <= 0x81: no carry into T3
	jnb	acc.7, amb_dn_n
	anl	a, #0x7f
	orl	a, r7
	jnz	amb_up_n
	mov	a, r1
	jb	acc.0, amb_up_n
amb_dn_n:
	ljmp	n_down
amb_up_n:
	ljmp	n_up

; Not normalised (T5 bit 7 clear, bit 6 set): mantissa (T5:T4:T3:T2) >> 7,
; exponent X - 127, round bit T2 bit 6. With A = 2 * (T2 & 0x7F): up iff A >= 0x82,
; unless A in [0x7A, 0x81] (then decided exactly).
unnorm:
	mov	a, r2
	add	a, r2
	add	a, #0x86		; C = (A >= 0x7A)
	jnc	u_down
	anl	a, #0xf8
	jz	amb_u
u_up:
	mov	a, r2
	rlc	a			; C = T2 bit 7, the new mantissa bit 0
	mov	a, r1
	rlc	a
	mov	dpl, a
	mov	a, r6
	rlc	a
	mov	dph, a
	mov	a, r4
	rlc	a
	mov	b, a
	inc	dptr
	mov	a, dph
	jz	up_dph0
; Pack, not normalised: E = r5 + 129.
packu:
	mov	a, r5
	add	a, #0x81
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret
u_down:
	mov	a, r2
	rlc	a
	mov	a, r1
	rlc	a
	mov	dpl, a
	mov	a, r6
	rlc	a
	mov	dph, a
	mov	a, r4
	rlc	a
	mov	b, a
	mov	a, r5
	add	a, #0x81
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret

; Ambiguous, not normalised: t = (T2 & 0x7F) + (D >> 16) <= 0x42 (T2 bit 7, the
; mantissa's bit 0, is unchanged); round bit t bit 6, sticky t bits 5..0 or D's
; low 16 bits, ties to even on T2 bit 7.
amb_u:
	lcall	lowpart
	mov	a, r2
	anl	a, #0x7f
	add	a, r3
	jnb	acc.6, amb_dn_u
	anl	a, #0x3f
	orl	a, r7
	jnz	amb_up_u
	mov	a, r2
	jb	acc.7, amb_up_u
amb_dn_u:
	ljmp	u_down
amb_up_u:
	ljmp	u_up

; The dropped part D = a0*b0 + 256*(lo(a0*b1) + lo(a1*b0)) < 3*2^16, from DPL = a0,
; DPH = a1 and b1, b0 at R0, R0-1: returns R1 = D >> 16 and R6 != 0 iff D & 0xFFFF.
lowpart:
	mov	a, dpl
	mov	b, @r0
	mul	ab			; a0*b1
	mov	r7, a
	dec	r0
	mov	a, dph
	mov	b, @r0
	mul	ab			; a1*b0
	add	a, r7
	mov	r7, a
	clr	a
	rlc	a
	mov	r3, a
	mov	a, dpl
	mov	b, @r0
	mul	ab			; a0*b0
	xch	a, b			; A = its high byte, B = D bits 7..0
	add	a, r7
	mov	r7, a			; D bits 15..8
	clr	a
	addc	a, r3
	mov	r3, a
	mov	a, r7
	orl	a, b
	mov	r7, a
	ret
