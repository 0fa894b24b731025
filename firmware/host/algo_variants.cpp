// The firmware's algorithm sources (firmware/algo/ss411.c, plain C99) built twice for the
// host: once in double precision (the off-line reference, as the paper's Matlab was) and
// once in float (what the target computes, without SDCC's float library), each in its
// own namespace so that both link into one program.
#include <math.h>
#include <stdint.h>
#include <string.h>

namespace ss_double {
#define SS_REAL_DOUBLE
#include "ss411.c"
#undef SS_REAL_DOUBLE
}  // namespace ss_double

#undef SS411_H
#undef SS_SQRT
#undef SS_COS
#undef SS_SIN
#undef R

namespace ss_float {
#include "ss411.c"
}  // namespace ss_float
