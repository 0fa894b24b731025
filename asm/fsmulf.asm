;------------------------------------------------------------------------------
; fsmulf.asm - faithfully rounded IEEE-754 single-precision multiply for the
; SS-411 firmware on the C8051F411 (CIP-51): the same drop-in ___fsmul as
; asm/fsmul.asm (calling convention, zeros, denormals, underflow, overflow,
; infinities and NaNs all as there), but the mantissa is FAITHFULLY rounded:
; the result is one of the two floats that bracket the exact product (an exact
; product is returned exactly), so its error is below one unit in the last place,
; not at most half of one. The model is reference_faithful() in
; tests/firmware/fsmul_rig.h; asm/README.md has the account.
;
; CALLING CONVENTION (as asm/fsmul.asm)
;   a in DPL, DPH, B, A (bits 7..0 .. 31..24); b on the stack, pushed low byte
;   first (SP-5 .. SP-2 at entry); result in DPL, DPH, B, A. Clobbers A, B, DPTR,
;   R0-R7 and the PSW flags (not RS1:RS0); reads the argument, writes no static
;   memory: reentrant, any register bank. Stack: at most 6 bytes above the return
;   address (the boundary exponents only).
;
; ALGORITHM
;   Mantissas ma = a2:a1:a0, mb = b2:b1:b0 (24 bits, hidden bit set), exact
;   product P = sum a_i*b_j 2^(8(i+j)), P in [2^46, 2^48). The sums below are in
;   units of 2^16 (the bytes of weight 2^16 and up); "hi" is a product's high byte.
;   a2*b2 comes first: its high byte >= 0x80 proves P >= 2^47.
;   - a2*b2 >= 0x8000 (about 60 % of random mantissas): 7 products,
;       S = a2b2*2^16 + (a1b2 + a2b1)*2^8 + a0b2 + a2b0 + a1b1 + hi(a0b1) + 0xFF,
;     mantissa S >> 8, exponent X - 126 (X = ea + eb). The dropped part
;     D = a0b0 + 2^8 (a1b0 + lo(a0b1)) is at most 16 776 705 < 2^24 = one unit of a
;     product >= 2; with the 0xFF the mantissa is floor((P - D + C) / 2^24) for an
;     effective C = 2^24 - 1 (S counts whole 2^16 units), and P - D + C lies in
;     [P, P + 2^24): the result is floor(P) or ceil(P) in units of 2^24, and P itself
;     when P is a multiple of 2^24. (hi(a0b1) rather than its mirror hi(a1b0): a0
;     is in a register, a1 in DPH, one clock dearer to load.)
;   - otherwise: 8 products, S = ... + hi(a1b0) + 2 (the same sum, a1b0's high byte
;     added, the constant 2); D < 3 * 2^16 and C = 2 * 2^16 + 0xFFFF (1 96 607)
;     lies in [D, 2^23): if S >= 2^31 the mantissa is S >> 8 (exponent X - 126),
;     else S >> 7 (exponent X - 127), faithful in either binade. S >> 7 is
;     shifted out of the sum's bytes first; the bit it carries out of the top byte
;     is S's bit 31, the test for the other binade.
;   No rounding carry can leave the mantissa (S < 2^32, and a truncation never
;   reaches the next binade), so the exponent is X - 127 + (1 if S >= 2^31).
;   Exponent range, boundary sums and the pack: as asm/fsmul.asm.
;
; TIMING (SYSCLK, CIP-51 Table 10.1, LCALL and RET included; pinned by
;   tests/firmware/fsmul_test.cpp, averaged by bench/fsmul_bench.cpp): see
;   asm/README.md.
;
; REGISTERS
;   r0  pointer into b on the stack   r5  X mod 256 (exponent X - 127 is r5 + 129)
;   r1  b2 with the hidden bit        r6  a2 with the hidden bit
;   r2, r3, r4, r7: sums; a0 in DPL and a1 in DPH until the result; F0 the sign
;------------------------------------------------------------------------------
	.module	fsmulf
	.globl	___fsmul

	.area	CSEG	(CODE)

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
; may reach a normal result.
exp_lo_slow:
	add	a, #0x82
	jnc	uflow
	dec	a			; Z = X - 127 = -1 (X = 126) or 0 (X = 127)
	clr	psw.1			; F1 = 0: the low boundary
	sjmp	edge
; X >= 380, A = X - 380 (from exp_hi, after the products): X >= 382 overflows;
; X = 380, 381 may stay normal.
exp_hi_edge:
	add	a, #0xfe
	jc	oflow
	dec	a			; Z = 253 or 254
	setb	psw.1			; F1 = 1: the high boundary
; Boundary exponent: run the multiply as a subroutine with a neutral exponent
; (the result's exponent field 128 + k, k = 1 for a product >= 2) and a positive
; sign, then rebuild the exponent.
edge:
	push	acc			; the true Z
	push	psw			; the true sign (F0) and the boundary (F1)
	clr	psw.5
	mov	r5, #0xff		; r5 + 129 = 128
	lcall	mac
	mov	c, b.7
	rlc	a			; the exponent field it produced: 128 + k
	add	a, #0x80		; k = 0 or 1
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

; Rare carries of the sums into T4 = r4 that run on into T5 = r7.
rip_n1:
	inc	r7
	sjmp	rip_n1_back
rip_n2:
	inc	r7
	sjmp	rip_n2_back

;------------------------------------------------------------------------------
___fsmul:
	; a: A = s e7..e1, B = e0 m22..m16
	mov	c, b.7
	rlc	a			; A = ea, C = sa
	jz	a_zero
	mov	psw.5, c		; F0 = sa
	setb	b.7			; hidden bit: B = a2m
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
	; X = ea + eb in 9 bits; fast path iff X in [128, 379]; r5 = X mod 256
	add	a, r5
	mov	r5, a
	jc	exp_hi
	jnb	acc.7, exp_lo_slow	; X < 128
; The products. Entry: B = a2m, r1 = b2m, r6 = a2m, r0 -> b3, DPL = a0, DPH = a1.
; (exp_hi, after the pack, has a copy of the instructions up to the decision.)
mac:
	mov	r3, dpl			; a0, until T3 takes r3
	mov	a, r1
	mul	ab			; a2*b2: T4 = r4 and T5 = r7 start as its bytes
	mov	r4, a
	mov	r7, b
	jnb	b.7, lt2
; ---- a2*b2 >= 0x8000: the product is >= 2; 7 products and the constant 0xFF.
ge2:
	dec	r0
	dec	r0			; -> b1
	; a0*b1: its high byte + 0xFF -> T2 (r2), the carry -> T3 (r3)
	mov	a, r3
	mov	b, @r0
	mul	ab
	mov	a, r1
	xch	a, b			; A = high byte, B = b2m for a0*b2
	add	a, #0xff
	mov	r2, a
	clr	a
	rlc	a
	xch	a, r3			; T3 = r3, A = a0
	; a0*b2 -> T2, T3 (T3:T2 <= 0xFE01 + 0x1FD: no carry out)
	mul	ab
	add	a, r2
	xch	a, r3			; A = T3, r3 = T2
	addc	a, b
	mov	r2, a			; T3 = r2, T2 = r3
	; a1*b1 -> T2, T3, carry -> T4 (b1 is read three times in a row: one pointer
	; move fewer than in the order of the rows)
	mov	a, dph
	mov	b, @r0
	mul	ab
	add	a, r3
	xch	a, r2			; A = T3, r2 = T2
	addc	a, b
	mov	r3, a			; T3 = r3, T2 = r2
	clr	a
	addc	a, r4
	mov	r4, a
	jc	rip_n1
rip_n1_back:
	; a2*b1 -> T3, T4, carry -> T5
	mov	a, r6
	mov	b, @r0
	mul	ab
	add	a, r3
	xch	a, r4			; A = T4, r4 = T3
	addc	a, b
	mov	r3, a			; T4 = r3, T3 = r4
	clr	a
	addc	a, r7
	mov	r7, a
	; a2*b0 -> T2 (only its carry is needed), T3, carry -> T4
	dec	r0			; -> b0
	mov	a, r6
	mov	b, @r0
	mul	ab
	add	a, r2
	mov	a, b
	addc	a, r4
	mov	r4, a			; T3 = r4
	clr	a
	addc	a, r3
	mov	r3, a			; T4 = r3
	jc	rip_n2
rip_n2_back:
	; a1*b2 -> T3, T4, T5 (S < 2^32: no carry out), straight into the result
	mov	a, dph
	mov	b, r1
	mul	ab
	add	a, r4
	mov	dpl, a
	mov	a, b
	addc	a, r3
	mov	dph, a
	clr	a
	addc	a, r7
	mov	b, a
; Pack, product >= 2: exponent E = r5 + 130; A = sign | E >> 1, B bit 7 = E bit 0
; (over the hidden bit).
packn:
	mov	a, r5
	add	a, #0x82
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret

; X = ea + eb >= 256, A = X - 256: the fast path needs X <= 379. The start of the
; products again (mac), so that the check costs no jump back: the decision takes
; the branch for a product >= 2 and falls through into the path below 2. About
; half the calls (the benchmark's exponents are within 2^+-24 of 1) come here.
hi_edge:
	ljmp	exp_hi_edge
exp_hi:
	add	a, #0x84		; C = (X >= 380)
	jc	hi_edge
	mov	r3, dpl			; a0, until T3 takes r3
	mov	a, r1
	mul	ab			; a2*b2: T4 = r4 and T5 = r7 start as its bytes
	mov	r4, a
	mov	r7, b
	jb	b.7, ge2
; ---- a2*b2 < 0x8000: 8 products and the constant 2 (the two SETB C below).
lt2:
	dec	r0
	dec	r0			; -> b1
	; a0*b1: its high byte -> T2
	mov	a, r3
	mov	b, @r0
	mul	ab
	mov	r2, b
	; a1*b0: its high byte + T2 + 1 -> T2, carry -> T3
	dec	r0			; -> b0
	mov	a, dph
	mov	b, @r0
	mul	ab
	mov	a, r1
	xch	a, b			; A = high byte, B = b2m for a0*b2
	setb	c
	addc	a, r2
	mov	r2, a
	clr	a
	rlc	a
	xch	a, r3			; T3 = r3, A = a0
	; a0*b2 + 1 -> T2, T3 (no carry out)
	mul	ab
	setb	c
	addc	a, r2
	xch	a, r3			; A = T3, r3 = T2
	addc	a, b
	mov	r2, a			; T3 = r2, T2 = r3
	; a2*b0 -> T2, T3, carry -> T4
	mov	a, r6
	mov	b, @r0
	mul	ab
	add	a, r3
	xch	a, r2			; A = T3, r2 = T2
	addc	a, b
	mov	r3, a
	clr	a
	addc	a, r4
	mov	r4, a
	jc	rip_u1
rip_u1_back:
	; a1*b1 -> T2 (final), T3, carry -> T4
	inc	r0			; -> b1
	mov	a, dph
	mov	b, @r0
	mul	ab
	add	a, r2
	mov	r2, a
	mov	a, b
	addc	a, r3
	mov	r3, a
	clr	a
	addc	a, r4
	mov	r4, a
	jc	rip_u2
rip_u2_back:
	; a1*b2 -> T3, T4, carry -> T5
	mov	a, dph
	mov	b, r1
	mul	ab
	add	a, r3
	xch	a, r4			; A = T4, r4 = T3
	addc	a, b
	mov	r3, a			; T4 = r3, T3 = r4
	clr	a
	addc	a, r7
	mov	r7, a
	; a2*b1 -> T3 (final), T4, T5
	mov	a, r6
	mov	b, @r0
	mul	ab
	add	a, r4
	mov	r4, a
	mov	a, b
	addc	a, r3
	mov	r3, a
	clr	a
	addc	a, r7			; S = A:r3:r4:r2 (T5..T2)
	; mantissa S >> 7 into DPL, DPH, B; a carry out of T5 means S >= 2^31
	xch	a, r2			; T5 into r2, A = T2
	rlc	a			; C = T2 bit 7
	mov	a, r4
	rlc	a
	mov	dpl, a
	mov	a, r3
	rlc	a
	mov	dph, a
	mov	a, r2
	rlc	a
	jc	u_norm
	; S < 2^31: exponent E = r5 + 129
	mov	b, a
	mov	a, r5
	add	a, #0x81
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret
u_norm:					; S >= 2^31 after all: mantissa S >> 8, E = r5 + 130
	mov	b, r2
	mov	dpl, r4
	mov	dph, r3
	mov	a, r5
	add	a, #0x82
	mov	c, psw.5
	rrc	a
	mov	b.7, c
	ret
rip_u1:
	inc	r7
	sjmp	rip_u1_back
rip_u2:
	inc	r7
	sjmp	rip_u2_back
