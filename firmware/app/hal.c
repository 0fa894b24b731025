/* SS-411 firmware: C8051F411 start-up, detector clocking, ADC0, UART0 and flash. */
#include "hal.h"

#include <C8051F410.h>

static void clock_49mhz(void);

/* Watchdog off before anything else: SDCC's start-up hook runs before the C
   initialisation (which may take longer than the watchdog's reset timeout). The clock
   goes to 49 MHz here too: at the reset clock (191 kHz) clearing and initialising the
   1.5 kB of XRAM variables would take about 80 ms. */
unsigned char _sdcc_external_startup(void)
{
    PCA0MD &= 0xBF;          /* WDTE = 0 */
    clock_49mhz();
    return 0;
}

void stage_begin(uint8_t id) { IDA0H = 0x80 | id; }
void stage_end(uint8_t id) { IDA0H = id; }

static void clock_49mhz(void)
{
    uint8_t i;
    OSCICN = 0x87;          /* internal oscillator, divide by 1: 24.5 MHz */
    PFE0CN &= 0xDF;
    FLSCL = 0x10;           /* FLRT: flash read timing for SYSCLK above 25 MHz, first */
    PFE0CN |= 0x20;
    CLKMUL = 0x00;          /* MULSEL = IntOsc / 2, MULDIV = x1: 4 x 12.25 = 49 MHz */
    CLKMUL |= 0x80;         /* MULEN */
    for (i = 0; i < 40; i++) {
    }                        /* > 5 us at 24.5 MHz */
    CLKMUL |= 0xC0;         /* MULINIT */
    while (!(CLKMUL & 0x20)) {
    }                        /* MULRDY */
    CLKSEL = 0x02;          /* SYSCLK = clock multiplier */
}

void hal_init(void)
{
    /* VDD monitor on at the high threshold and as a reset source (flash writes need it;
       a brown-out resets); the missing-clock detector too (a lost clock multiplier resets
       instead of stopping the CPU) */
    VDM0CN = 0xA0;
    RSTSRC = 0x06;
    /* Ports: P0.4 TX push-pull; P1.0 SI and P1.1 CLK push-pull, low; P1.4/P1.5 analog */
    P1_0 = 0;
    P1_1 = 0;
    P0MDOUT |= 0x10;
    P1MDOUT |= 0x03;
    P1MDIN &= 0xCF;
    P1SKIP |= 0x33;
    XBR0 = 0x01;            /* UART0 on P0.4/P0.5 */
    XBR1 = 0x40;            /* crossbar on, weak pull-ups on */
    /* Timer 1: UART0 baud, SYSCLK / (2 x 213) = 115023 Bd (-0.15 %);
       Timer 0: 16-bit exposure timer at SYSCLK / 48 */
    CKCON = 0x08 | 0x02;    /* T1M = SYSCLK, SCA = SYSCLK / 48, T0M = prescaled */
    TMOD = 0x21;
    TH1 = 256 - 213;
    TL1 = TH1;
    TR1 = 1;
    SCON0 = 0x10;           /* 8N1, REN0 */
    /* ADC0: 2.2 V reference with the temperature sensor on; SAR = 49 MHz / 17 = 2.88 MHz;
       pre-tracking so that a conversion samples at its start */
    REF0CN = 0x17;
    ADC0CF = 0x80;          /* AD0SC = 16 */
    ADC0TK = 0xFB;
    ADC0CN = 0x80;
    ES0 = 1;
    EA = 1;
}

/* ---- Detector ------------------------------------------------------------ */

/* A CLK pulse of 3 SYSCLK high (61 ns >= 50 ns); the loops make the period > 125 ns. */
#define CLK_PULSE()  do { P1_1 = 1; __asm nop __endasm; P1_1 = 0; } while (0)

static uint16_t convert(uint8_t mux)
{
    uint8_t lo;
    ADC0MX = mux;
    AD0INT = 0;
    AD0BUSY = 1;
    while (!AD0INT) {
    }
    lo = ADC0L;
    return ((uint16_t)ADC0H << 8) | lo;
}

/* SI high across the rising edge of clock 1, which samples it (docs/BOARD.md) */
static void si_pulse(void)
{
    P1_0 = 1;
    CLK_PULSE();
    P1_0 = 0;
}

void det_flush(void)
{
    uint8_t k;
    si_pulse();
    for (k = 1; k < 129; k++) CLK_PULSE();
}

/* ADC0 in pre-tracking mode: a conversion samples at its start (at least 6 SYSCLK
   after a rising CLK edge, docs/BOARD.md), so the readout starts one conversion and
   does the previous pixel's bookkeeping while it runs. */
#define ADC_START(mux) do { ADC0MX = (mux); AD0INT = 0; AD0BUSY = 1; } while (0)

/* The conversion's result once AD0INT says it is done. A macro, not a function: a
   function whose first instruction is its own wait loop has its entry address hit on
   every pass, and sdcdb (which counts calls by entry and exit breakpoints) then sees
   thousands of calls with no return, overflows its call stack and reports main's exit
   (docs/DEBUGGING.md). Inline it also saves the LCALL and RET per sample. */
#define ADC_WAIT(v)                            \
    do {                                       \
        while (!AD0INT) {                      \
        }                                      \
        lo = ADC0L;                            \
        (v) = ((uint16_t)ADC0H << 8) | lo;     \
    } while (0)

/* The exposure is started by det_start and read out by det_readout, so that the main loop
   can go round (and kick the watchdog) during a long one. */
void det_start(uint16_t exposure_us)
{
    uint16_t ticks;
    uint8_t k;
    if (exposure_us < EXPOSURE_MIN_US) exposure_us = EXPOSURE_MIN_US;
    if (exposure_us > EXPOSURE_MAX_US) exposure_us = EXPOSURE_MAX_US;
    /* Timer 0 runs at 49 MHz / 48 = 1.0208 ticks per us */
    ticks = exposure_us - EXPOSURE_MIN_US + 1;
    ticks += ticks / 48;
    TR0 = 0;
    TF0 = 0;
    TMR0 = (uint16_t)(0 - ticks);
    /* The flush readout resets the integrators; integration starts at its clock 18
       (docs/BOARD.md) and ends at the next SI. */
    si_pulse();
    for (k = 1; k < 18; k++) CLK_PULSE();
    TR0 = 1;
    for (; k < 129; k++) CLK_PULSE();
}

/* The exposure left, in units of 256 Timer 0 ticks (0.25 ms), rounded down. */
uint8_t det_left(void) { return TF0 ? 0 : 0xFF - TH0; }

__xdata uint16_t det_crc;

uint16_t det_readout(__xdata uint16_t *image, __pdata uint16_t *bg)
{
    uint16_t top = 0, v, best = 0xFFFF, s1 = 0, s2 = 0;
    __xdata uint16_t *p2 = image + 128;
    uint8_t k, lo;
    while (!TF0) {
    }
    TR0 = 0;
    /* SI ends the integration; clock 1 puts pixels 0 and 128 on AO1 and AO2. Each
       pixel is stored, checked for the brightest, added to its 8-pixel block and to
       the image's CRC (CRC0: pixel k, then 128 + k) while the next conversion runs; the
       dark level (ss_background: the smallest rounded block mean) comes out of the
       readout for nothing. */
    crc0_set(0xFFFF);
    si_pulse();
    k = 0;
    ADC_START(0x0C);         /* AO1 on P1.4: pixel 0 */
    do {
        ADC_WAIT(v);
        ADC_START(0x0D);     /* AO2 on P1.5: pixel 128 + k */
        *image++ = v;
        CRC0IN = v;
        CRC0IN = v >> 8;
        if (v > top) top = v;
        s1 += v;
        ADC_WAIT(v);
        CLK_PULSE();         /* next pixel; the 129th clock ends the readout */
        if (k != 127) ADC_START(0x0C);
        *p2++ = v;
        CRC0IN = v;
        CRC0IN = v >> 8;
        if (v > top) top = v;
        s2 += v;
        if ((k & 7) == 7) {
            s1 = (s1 + 4) >> 3;
            if (s1 < best) best = s1;
            s2 = (s2 + 4) >> 3;
            if (s2 < best) best = s2;
            s1 = 0;
            s2 = 0;
        }
    } while (++k < 128);
    *bg = best;
    det_crc = crc0_get();
    return top;
}

/* The readout's CRC of the image again (pixel k, then 128 + k). */
uint16_t det_image_crc(const __xdata uint16_t *image)
{
    const __xdata uint8_t *a = (const __xdata uint8_t *)image, *b = a + 256;
    uint8_t k = 128;
    crc0_set(0xFFFF);
    do {
        CRC0IN = *a++;
        CRC0IN = *a++;
        CRC0IN = *b++;
        CRC0IN = *b++;
    } while (--k);
    return crc0_get();
}

int16_t hal_temperature(void)
{
    /* DS 5.x: V = 0.900 V + 2.95 mV/degC x T; one code is 2200/4096 mV */
    uint32_t mv100 = (uint32_t)convert(0x18) * 220000UL / 4096;  /* 0.01 mV */
    int32_t t = ((int32_t)mv100 - 90000L) * 10 / 295;            /* 0.1 degC */
    return (int16_t)t;
}

/* ---- UART0 --------------------------------------------------------------- */

#define TX_SIZE 64
static __xdata uint8_t tx_ring[TX_SIZE];
static volatile uint8_t tx_head, tx_tail, tx_busy;

__xdata uint8_t rx_buf[RX_MAX];
volatile uint8_t rx_len, rx_ready;
volatile uint16_t rx_errors, rx_bad_crc, rx_too_short;
static uint8_t rx_pos, rx_esc, rx_bad, rx_sync;
/* CRC-16/MCRF4XX of the frame so far, a byte at a time in 8-bit steps (CRC0 belongs to
   the main loop). With d = c ^ low byte, d ^= d << 4 (8 bits), the reflected CCITT
   update is  new = (d << 8 | high byte) ^ (d >> 4) ^ (d << 3): no table, and only A, B
   and R7 in the ISR, so it pushes fewer registers on the deepest stack path. */
static __pdata uint8_t rx_crc_lo, rx_crc_hi;
/* ++ of a 16-bit counter in PDATA a byte at a time (SDCC keeps the counters little-endian):
   the plain ++ loads both bytes into two more registers that the ISR would then push. */
#define COUNT(v) do { if (!++*(volatile __pdata uint8_t *)&(v)) ++*((volatile __pdata uint8_t *)&(v) + 1); } while (0)

/* The receiver checks each frame's length and CRC as it arrives and keeps only good
   ones: a FEND ends a frame and opens the next, so a frame left unterminated (or any
   other garbage) is dropped when the next frame's opening FEND arrives and never
   occupies the buffer the next command needs. */
void uart0_isr(void) __interrupt(4)
{
    if (RI0) {
        uint8_t c = SBUF0;
        RI0 = 0;
        if (c == 0xC0) {
            /* FEND: ends a frame and opens the next; empty frames are ignored */
            if (rx_sync && rx_pos) {
                if (rx_bad || rx_ready)
                    COUNT(rx_errors);
                else if (rx_pos < 5)
                    COUNT(rx_too_short);
                else if (rx_crc_lo || rx_crc_hi)
                    COUNT(rx_bad_crc);
                else {
                    c = rx_pos;  /* through a register: one pointer register less to push */
                    rx_len = c;
                    rx_ready = 1;
                }
            }
            rx_sync = 1;
            rx_pos = 0;
            rx_esc = 0;
            rx_bad = 0;
            rx_crc_lo = 0xFF;
            rx_crc_hi = 0xFF;
        } else if (rx_sync) {
            if (rx_esc) {
                rx_esc = 0;
                if (c == 0xDC)
                    c = 0xC0;
                else if (c == 0xDD)
                    c = 0xDB;
                else
                    rx_bad = 1;
            } else if (c == 0xDB) {
                rx_esc = 1;
                goto done;
            }
            if (rx_pos < RX_MAX) {
                if (!rx_ready) rx_buf[rx_pos] = c;
                rx_pos++;
                c ^= rx_crc_lo;
                c ^= c << 4;
                rx_crc_hi ^= c >> 4;
                rx_crc_lo = rx_crc_hi ^ (uint8_t)(c << 3);
                rx_crc_hi = c ^ (c >> 5);
            } else {
                rx_bad = 1;  /* oversized */
            }
        }
    }
done:
    if (TI0) {
        TI0 = 0;
        uint8_t t = tx_tail;
        if (tx_head != t) {
            SBUF0 = tx_ring[t];
            tx_tail = (t + 1) & (TX_SIZE - 1);
        } else {
            tx_busy = 0;
        }
    }
}

void uart_put(uint8_t c)
{
    uint8_t next = (tx_head + 1) & (TX_SIZE - 1);
    while (next == tx_tail) {
    }                        /* full: the ISR drains it */
    ES0 = 0;
    if (!tx_busy) {
        tx_busy = 1;
        SBUF0 = c;
    } else {
        tx_ring[tx_head] = c;
        tx_head = next;
    }
    ES0 = 1;
}

uint8_t uart_tx_idle(void) { return !tx_busy; }

/* ---- Flash --------------------------------------------------------------- */

/* The erase stalls the CPU for 20 ms, longer than the watchdog's period: the watchdog is
   off across it and restarted (kicked) after it. */
__xdata uint8_t flash_key;

void flash_erase_page(uint16_t addr)
{
    uint8_t ea = EA;
    if (addr < 0x7400 || addr >= 0x7C00) return;   /* the patch area and the configuration page (config.h) */
    wdt_off();
    EA = 0;
    FLKEY = flash_key;
    FLKEY = 0xF1;
    PSCTL = 0x03;           /* PSWE | PSEE */
    *(__xdata uint8_t *)addr = 0;
    PSCTL = 0x00;
    EA = ea;
    wdt_kick();
}

void flash_write(uint16_t addr, const __xdata uint8_t *src, uint16_t n)
{
    uint8_t ea = EA;
    if (addr < 0x7400 || addr + n > 0x7C00) return;
    while (n--) {
        EA = 0;
        FLKEY = flash_key;
        FLKEY = 0xF1;
        PSCTL = 0x01;       /* PSWE */
        *(__xdata uint8_t *)addr = *src;
        PSCTL = 0x00;
        EA = ea;
        addr++;
        src++;
    }
}

uint8_t flash_read(uint16_t addr) { return *(__code uint8_t *)addr; }

/* The configuration registers written again on every main-loop pass, so that an upset
   of one (the baud timer's mode, the crossbar, an interrupt enable) lasts one pass. Only
   registers without flags a write could lose; SCON0 keeps its TI0/RI0. */
void hal_refresh(void)
{
    OSCICN = 0x87;
    FLSCL = 0x10;
    CLKSEL = 0x02;
    VDM0CN = 0xA0;
    RSTSRC = 0x06;
    P0MDOUT |= 0x10;
    P1MDOUT |= 0x03;
    P1MDIN &= 0xCF;
    P1SKIP |= 0x33;
    XBR0 = 0x01;
    XBR1 = 0x40;
    CKCON = 0x0A;
    TMOD = 0x21;
    TH1 = 256 - 213;
    TR1 = 1;
    SCON0 &= 0x13;
    SCON0 |= 0x10;
    REF0CN = 0x17;
    ADC0CF = 0x80;
    ADC0TK = 0xFB;
    AD0EN = 1;
    EIE1 = 0;
    EIE2 = 0;
    IE = 0x90;              /* EA, ES0 */
    /* A transmitter whose chain stopped (a TI0 lost to an upset of the baud timer or of
       the UART code) would fill the ring and stall the main loop: when the ring has not
       moved for 2 ms (a byte takes 87 us; PCA0H counts 62.7 us while the watchdog runs),
       TI0 restarts it. */
    {
        static __xdata uint8_t tail_seen, moved_at;
        uint8_t now;
        now = PCA0L;        /* latches PCA0H */
        now = PCA0H;
        if (!tx_busy || tx_tail != tail_seen) {
            tail_seen = tx_tail;
            moved_at = now;
        } else if ((uint8_t)(now - moved_at) > 32) {
            moved_at = now;
            TI0 = 1;
        }
    }
}

/* ---- Watchdog and reset ----------------------------------------------------- */

/* PCA0 module 5 on SYSCLK / 12 (4.083 MHz): a kick gives 256 x WDT_CPL5 + (256 - PCA0L)
   PCA clocks, WDT_CPL5 x 62.7 us plus up to 62.7 us more. */
void wdt_kick(void)
{
    if (!(PCA0MD & 0x40)) {
        /* off (after start-up, an idle wait or a flash erase; or an upset cleared WDTE) */
        PCA0MD = 0x00;      /* CPS = SYSCLK / 12 */
        PCA0CPL5 = WDT_CPL5;
        PCA0MD = 0x40;      /* WDTE */
    }
    PCA0CPL5 = WDT_CPL5;    /* an upset of the period lasts one kick */
    PCA0CPH5 = 0;
}

void wdt_off(void) { PCA0MD &= 0xBF; }

void sw_reset(void)
{
    while (!uart_tx_idle()) {
    }                        /* let a reply already queued go out */
    RSTSRC = 0x16;           /* SWRSF, with PORSF and MCDRSF kept */
}

/* ---- CRC0 (16-bit CCITT, MSB first) ----------------------------------------- */

void crc0_set(uint16_t v)
{
    CRC0CN = 0x10;           /* CRC0SEL: 16-bit; CRC0PNT = 0 */
    CRC0DAT = v;
    CRC0DAT = v >> 8;
}

uint16_t crc0_get(void)
{
    uint8_t lo;
    CRC0CN = 0x10;
    lo = CRC0DAT;
    return (uint16_t)CRC0DAT << 8 | lo;
}

/* CRC-16/MCRF4XX is the reflected CCITT CRC: each byte goes in bit-reversed (CRC0FLIP)
   and the result comes out bit-reversed. */
uint16_t crc0_reflect(uint16_t v)
{
    uint8_t lo;
    CRC0FLIP = v >> 8;
    lo = CRC0FLIP;
    CRC0FLIP = v;
    return (uint16_t)CRC0FLIP << 8 | lo;
}

uint16_t crc0_flash_run(uint16_t state, uint16_t addr, uint16_t n)
{
    const __code uint8_t *p = (const __code uint8_t *)addr;
    crc0_set(state);
    while (n--) {
        CRC0FLIP = *p++;
        CRC0IN = CRC0FLIP;
    }
    return crc0_get();
}

uint16_t crc16_flash(uint16_t addr, uint16_t n) { return crc0_reflect(crc0_flash_run(0xFFFF, addr, n)); }

uint16_t crc16_xram(const __xdata uint8_t *p, uint16_t n)
{
    crc0_set(0xFFFF);
    while (n--) {
        CRC0FLIP = *p++;
        CRC0IN = CRC0FLIP;
    }
    return crc0_reflect(crc0_get());
}
