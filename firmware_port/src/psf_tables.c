/* The generated reference tables (const: flash on the target). */
#include "psf_tables.h"

const psf_tables_t *psf_tables_default(void)
{
    return &PSF_TABLES_DEFAULT;
}
