/* NSP on UART0 (docs/ICD.md): SLIP frames, CRC-16/MCRF4XX, the command set. */
#ifndef SS411_PROTOCOL_H
#define SS411_PROTOCOL_H

#include <stdint.h>

#define NSP_ADDR 0x40

/* The latest measurement, as SUN_VECTOR sends it (docs/ICD.md). */
typedef struct {
    float x, y, z;
    uint8_t status;        /* bit 0 valid, 1 saturated, 2 too dark, 3 exposure at a limit */
    uint8_t fault;         /* enum ss_fault */
    uint8_t image_type;    /* Table 2 type 0-4, 255 none */
    uint8_t iterations;
    float residual;        /* NLSQ rms, ADC counts */
    uint16_t exposure_us;
    int16_t temperature;   /* 0.1 degC */
    uint16_t frame;        /* acquisitions since reset */
    float m_x, m_y;        /* mean pair positions, pixels */
} sun_report_t;

/* fault 9: a check before the valid bit failed (docs/ICD.md) */
#define FW_FAULT_CHECK 9

extern __xdata sun_report_t report;
/* The report's CRC: taken when it is complete, checked before SUN_VECTOR sends it. */
void report_seal(void);
/* Checks failed since reset (configuration, image, report, results); HEALTH reports it. */
extern __xdata uint16_t check_errors;
/* CRC commands waiting for the code scan (main.c) to finish; it answers each. */
extern __xdata uint8_t crc_requests;
void nsp_reply_crc(uint16_t crc);
extern volatile uint8_t sync_pending;
extern __xdata uint16_t frame_counter;

/* Handles a received frame if one is waiting; 1 if one was. */
uint8_t nsp_poll(void);

#endif
