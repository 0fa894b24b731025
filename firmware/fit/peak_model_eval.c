/* The firmware's evaluation of the generated peak model (firmware/algo/peak_model_coeffs.h)
 * as plain C99 in single precision: a test fixture, compiled on the host for
 * peak_fit_test (against the C++ model) and by SDCC for the mcs51 (ctest
 * peak_model_coeffs_sdcc). */
#include "peak_model_coeffs.h"

float peak_model_value(float u);
float peak_model_slope(float u);

float peak_model_value(float u)
{
    const float v = u * u;
    if (v >= PEAK_UMAX2)
        return 0.0f;
    return ((PEAK_C1 * v + PEAK_C2) * v + PEAK_C3) / ((PEAK_C4 * v + PEAK_C5) * v + PEAK_C6);
}

float peak_model_slope(float u)
{
    const float v = u * u;
    float d;
    if (v >= PEAK_UMAX2)
        return 0.0f;
    d = (PEAK_C4 * v + PEAK_C5) * v + PEAK_C6;
    return u * ((PEAK_D2 * v + PEAK_D1) * v + PEAK_D0) / (d * d);
}
