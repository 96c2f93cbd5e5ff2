/* observe.c -- what `flnn-sym sil` reads of a ${p}_state, through ${p}.h only.
 *
 * Compiled with ${p}.c into the shared object the software-in-the-loop run loads, so that
 * the size and the fields of the state come from the header the library was built with,
 * never from a copy of its layout in Python. Not part of the library.
 */
#include <math.h>
#include <stddef.h>

#include "${p}.h"

/* sizeof(${p}_state), the bytes one controller instance needs. */
size_t ${p}_sil_state_size(void);
/* The bits of ${p}_real: 64 (double) or 32 (float). */
int ${p}_sil_real_bits(void);
/* out = (|W_hat|, |Delta_hat|, saturated): Frobenius norms and the anti-windup flag. */
void ${p}_sil_observe(const ${p}_state *state, double out[3]);

size_t ${p}_sil_state_size(void)
{
    return sizeof(${p}_state);
}

int ${p}_sil_real_bits(void)
{
    return ${P}_REAL_BITS;
}

void ${p}_sil_observe(const ${p}_state *state, double out[3])
{
    double w = 0.0, d = 0.0;
    size_t i;
    for (i = 0; i < ${P}_W_HAT_SIZE; ++i) w += (double)state->W_hat[i] * (double)state->W_hat[i];
    for (i = 0; i < ${P}_DELTA_HAT_SIZE; ++i) {
        d += (double)state->Delta_hat[i] * (double)state->Delta_hat[i];
    }
    out[0] = sqrt(w);
    out[1] = sqrt(d);
    out[2] = (double)state->saturated;
}
