/* The tendon bank's per-tick plant math: the compiled twin of envs/tendon_bank.py (_RefChannel, i.e.
 * envs/psf_module.py's PsfModule) and hand_urdf/tendon.py's TendonPath.
 *
 * Bit-identical to the Python reference: every expression keeps Python's operation order (IEEE double,
 * compiled with -ffp-contract=off and no fast-math, so no fused multiply-adds), min/max keep Python's
 * argument semantics, and math.hypot is CPython 3.11's own compensated vector_norm, ported step for step
 * (glibc's hypot rounds differently in the last bit); cos, sin, atan2, asin, sqrt, floor are libm's, which
 * Python's math module calls too.
 */
#include "tendon_bank.h"

#include <float.h>
#include <math.h>

/* ------------------------------------------------------------------ Python's math, exactly */
/* CPython 3.11 Modules/mathmodule.c vector_norm for two finite coordinates (math.hypot) */
static double vector_norm2(double v0, double v1, double max)
{
    const double T27 = 134217729.0; /* ldexp(1.0, 27) + 1.0: Dekker's split */
    double vec[2] = {v0, v1};
    double x, scale, oldcsum, csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0, t, hi, lo, h;
    int max_e, i;
    if (max == 0.0) {
        return max;
    }
    frexp(max, &max_e);
    if (max_e < -1023) {
        /* ldexp(1.0, -max_e) would overflow: scale the subnormals up (exact, DBL_MIN is a power of 2) */
        return DBL_MIN * vector_norm2(v0 / DBL_MIN, v1 / DBL_MIN, max / DBL_MIN);
    }
    scale = ldexp(1.0, -max_e);
    for (i = 0; i < 2; i++) {
        x = vec[i];
        x *= scale;
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = hi * hi;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
        x = 2.0 * hi * lo;
        oldcsum = csum;
        csum += x;
        frac2 += (oldcsum - csum) + x;
        frac3 += lo * lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    x = h;
    t = x * T27;
    hi = t - (t - x);
    lo = x - hi;
    x = -hi * hi;
    oldcsum = csum;
    csum += x;
    frac1 += (oldcsum - csum) + x;
    x = -2.0 * hi * lo;
    oldcsum = csum;
    csum += x;
    frac2 += (oldcsum - csum) + x;
    x = -lo * lo;
    oldcsum = csum;
    csum += x;
    frac3 += (oldcsum - csum) + x;
    x = csum - 1.0 + (frac1 + frac2 + frac3);
    return (h + x / (2.0 * h)) / scale;
}

double tb_py_hypot(double x, double y)
{
    double a = fabs(x), b = fabs(y), max = 0.0;
    if (isinf(a) || isinf(b)) {
        return INFINITY;
    }
    if (isnan(a) || isnan(b)) {
        return NAN;
    }
    if (a > max) {
        max = a;
    }
    if (b > max) {
        max = b;
    }
    return vector_norm2(a, b, max);
}

/* CPython's m_atan2 for finite arguments: y == 0 is answered without libm */
static double py_atan2(double y, double x)
{
    if (y == 0.0) {
        return copysign(1.0, x) == 1.0 ? copysign(0.0, y) : copysign(M_PI, y);
    }
    return atan2(y, x);
}

/* Python's max(a, b) / min(a, b): the first argument unless the second compares greater / smaller */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* ------------------------------------------------------------------ tendon path (hand_urdf.tendon) */
enum { NONE = 0, A_ONLY = 1, B_ONLY = 2, A_AND_B = 3 };

/* common tangent from element 1 to element 2 (tendon.tangent): straight length and direction */
static void tangent(double x1, double y1, double r1, double x2, double y2, double r2, double *s, double *phi)
{
    double dx = x2 - x1, dy = y2 - y1;
    double big_l = tb_py_hypot(dx, dy);
    double dr = r2 - r1;
    *s = sqrt(big_l * big_l - dr * dr);
    *phi = py_atan2(dy, dx) - asin(dr / big_l);
}

static double moment(double px, double py, double phi) { return py * cos(phi) - px * sin(phi); }

static void rotate(double q, double px, double py, double *x, double *y)
{
    double c = cos(q), s = sin(q);
    *x = c * px - s * py;
    *y = s * px + c * py;
}

/* tendon._bk_exit: (straight + r * exit angle, moment arm) of the PIP (or thumb IP) bushing and knot */
static void bk_exit(const tb_channel *c, double q, double *path, double *arm)
{
    double kx, ky, s, phi;
    rotate(q, c->pip_kx, c->pip_ky, &kx, &ky);
    tangent(c->pip_bx, c->pip_by, c->pip_r, kx, ky, 0.0, &s, &phi);
    *path = s + c->pip_r * phi;
    *arm = moment(kx, ky, phi);
}

/* tendon._mcp_branch's (path part, moment arm) */
static void mcp_branch(const tb_channel *c, double q, int32_t branch, double *path, double *arm)
{
    double r = c->r, s, phi, x, y;
    if (branch == B_ONLY || branch == A_AND_B) {
        rotate(q, c->bx, c->by, &x, &y);
        if (branch == B_ONLY) {
            tangent(c->ex, c->ey, 0.0, x, y, r, &s, &phi);
            *path = s - r * phi + r * q + c->s_bc;
            *arm = moment(c->ex, c->ey, phi);
            return;
        }
        tangent(c->ax, c->ay, r, x, y, r, &s, &phi);
        *path = s + r * q + c->s_ea - r * c->phi_ea + c->s_bc;
        *arm = moment(c->ax, c->ay, phi) - r;
        return;
    }
    rotate(q, c->cx, c->cy, &x, &y);
    if (branch == NONE) {
        tangent(c->ex, c->ey, 0.0, x, y, r, &s, &phi);
        *path = s + r * (q - phi);
        *arm = moment(c->ex, c->ey, phi);
        return;
    }
    tangent(c->ax, c->ay, r, x, y, r, &s, &phi);
    *path = s + r * q + c->s_ea - r * c->phi_ea;
    *arm = moment(c->ax, c->ay, phi) - r;
}

/* TendonPath.__call__: (l, dl/dq1, dl/dq2); for the thumb q1 is the IP angle and q2 is ignored */
void tb_path(const tb_channel *c, double q1, double q2, double *length, double *m1, double *m2)
{
    double mp, ma, pp, pa;
    int32_t i = 0;
    if (c->thumb) {
        bk_exit(c, q1, &pp, &pa);
        *length = c->p0_pip - pp;
        *m1 = pa;
        *m2 = 0.0;
        return;
    }
    while (i < c->n_switch && q1 >= c->switches[i]) {
        i++;
    }
    mcp_branch(c, q1, c->branches[i], &mp, &ma);
    bk_exit(c, q2, &pp, &pa);
    *length = (c->p0_mcp - mp) + (c->p0_pip - pp);
    *m1 = ma;
    *m2 = pa;
}

/* ------------------------------------------------------------------ sliding block (actuator.SlidingBlock) */
static double spring_force(const tb_channel *c, double y)
{
    if (y <= c->y_max) {
        return c->ks * y;
    }
    return c->t_stop + c->k_es * (y - c->y_max);
}

static double residual(const tb_channel *c, double y, double y0, double s)
{
    double r = c->c_dt * (y - y0) + spring_force(c, y);
    if (y < s) {
        r -= c->kc * (s - y);
    }
    return r;
}

static void block_step(tb_channel *c, double s)
{
    double y0 = c->y, y, lo, f_lo, b1, b2, bs[2], f_b, slope, t;
    int k;
    if (c->rigid) {
        double y_free = c->c_dt * y0 / (c->c_dt + c->ks);
        y = py_max(py_max(s, y_free), 0.0);
        t = y == s ? c->c_dt * (y - y0) + spring_force(c, y) : 0.0;
        c->y = y;
        c->tension = py_max(t, 0.0);
        return;
    }
    lo = 0.0;
    f_lo = residual(c, 0.0, y0, s);
    if (f_lo >= 0.0) {
        y = 0.0;
    } else {
        if (s < c->y_max) {
            b1 = s;
            b2 = c->y_max;
        } else {
            b1 = c->y_max;
            b2 = s;
        }
        bs[0] = b1;
        bs[1] = b2;
        y = -1.0;
        for (k = 0; k < 2; k++) {
            double b = bs[k];
            if (b <= lo) {
                continue;
            }
            f_b = residual(c, b, y0, s);
            if (f_b >= 0.0) {
                y = lo - f_lo * (b - lo) / (f_b - f_lo);
                break;
            }
            lo = b;
            f_lo = f_b;
        }
        if (y < 0.0) { /* beyond both kinks: slack cable on the end stop */
            slope = c->c_dt + (lo >= c->y_max ? c->k_es : c->ks) + (lo < s ? c->kc : 0.0);
            y = lo - f_lo / slope;
        }
    }
    c->y = y;
    c->tension = s > y ? c->kc * (s - y) : 0.0;
}

static double block_displacement(const tb_channel *c) { return py_min(0.5 * c->y, c->travel); }

/* ------------------------------------------------------------------ motor (actuator.GearMotor) */
static void motor_step(tb_channel *c, double duty, double tension)
{
    double target, x;
    if (duty > c->deadband) {
        target = py_max(0.0, c->v0 * (duty - tension / c->stall));
    } else if (duty < -c->deadband) {
        target = c->v0 * duty;
    } else {
        target = 0.0;
    }
    c->speed += (target - c->speed) * c->blend;
    if (duty >= 0.0 && c->speed < 0.0) { /* not back-drivable */
        c->speed = 0.0;
    }
    x = c->excursion + c->speed * c->dt;
    if (x <= c->x_lo || x >= c->x_hi) {
        x = py_min(py_max(x, c->x_lo), c->x_hi);
        c->speed = 0.0;
    }
    c->excursion = x;
}

/* ------------------------------------------------------------------ the bank */
void tb_reset(tb_bank *b)
{
    int32_t i;
    for (i = 0; i < b->n; i++) {
        tb_channel *c = &b->ch[i];
        c->excursion = 0.0;
        c->speed = 0.0;
        c->y = 0.0;
        c->tension = 0.0;
        c->block_due = 0;
        c->prev_disp = block_displacement(c);
    }
}

void tb_sense(tb_bank *b, int32_t noise_i)
{
    int32_t i;
    for (i = 0; i < b->n; i++) {
        tb_channel *c = &b->ch[i];
        double *q = b->q + 3 * i, *qd = b->qd + 3 * i, length, m1, m2, disp, ideal;
        const double *qi = b->q_in + c->offset, *qdi = b->qd_in + c->offset;
        int64_t code;
        if (c->thumb) {
            q[0] = qi[0];
            q[1] = c->q0;
            q[2] = qi[1];
            qd[0] = qdi[0];
            qd[1] = 0.0;
            qd[2] = qdi[1];
        } else {
            q[0] = qi[0];
            q[1] = qi[1];
            q[2] = qi[2];
            qd[0] = qdi[0];
            qd[1] = qdi[1];
            qd[2] = qdi[2];
        }
        tb_path(c, q[0], c->thumb ? 0.0 : q[1], &length, &m1, &m2);
        b->arms[2 * i] = m1;
        b->arms[2 * i + 1] = m2;
        b->length[i] = length;
        if (c->block_due) { /* once per tick, whatever the number of sense calls */
            c->prev_disp = block_displacement(c);
            block_step(c, c->excursion - length);
            c->block_due = 0;
        }
        b->tension[i] = c->tension;
        b->elastic[i] = c->ks * py_min(c->y, c->y_max);
        b->excursion[i] = c->excursion;
        disp = block_displacement(c);
        b->disp[i] = disp;
        if (c->skew) {
            disp = c->prev_disp + c->frac * (disp - c->prev_disp);
        }
        if (disp != disp) { /* NaN from a diverged state: read the block at rest */
            disp = 0.0;
        }
        ideal = (c->x0 + disp) * c->scale;
        if (b->noise) {
            ideal += b->noise[(int64_t)i * b->noise_stride + noise_i];
        }
        code = (int64_t)floor(ideal + 0.5);
        b->codes[i] = code < 0 ? 0 : (code > c->max_code ? c->max_code : code);
        b->counts[i] = (int64_t)floor(c->excursion / c->mpc);
    }
}

int32_t tb_actuate(tb_bank *b)
{
    int32_t i, j;
    for (i = 0; i < b->n; i++) { /* every duty is checked before anything changes */
        double d = b->duty[i];
        if (!(d >= -1.0 && d <= 1.0)) {
            return i;
        }
    }
    for (i = 0; i < b->n; i++) {
        tb_channel *c = &b->ch[i];
        const double *q = b->q + 3 * i, *qd = b->qd + 3 * i;
        double t = c->tension, *tau_out = b->torques + 2 * i, *f = b->forces + c->offset;
        tau_out[0] = 0.0;
        tau_out[1] = 0.0;
        for (j = 0; j < c->n_tendon; j++) {
            double arm = b->arms[2 * i + j];
            double tau = t * arm - c->k * (q[j] - c->spring_zero[j]) - c->damping[j] * qd[j];
            if (tau < 0.0 && q[j] < c->band_edge) {
                /* the extension stop's fade and band damping (PsfModule.joint_torques says why) */
                double above = q[j] - c->q0;
                tau *= py_max(0.0, above) / c->stop_band;
                if (above > 0.0) {
                    tau -= c->stop_damping[j] * qd[j];
                }
            }
            tau_out[j] = tau;
            f[j] = tau;
        }
        f[c->n_tendon] = -c->pad_k * q[2] - c->pad_c * qd[2];
        if (c->mu != 0.0) {
            double fr = c->mu * t, *bd = b->bounds + c->tendon_offset;
            for (j = 0; j < c->n_tendon; j++) {
                double tau = tau_out[j];
                bd[j] = fr * fabs(b->arms[2 * i + j]);
                if ((tau > 0.0 && q[j] > c->hi_edge[j]) || (tau < 0.0 && q[j] < c->lo_edge[j])) {
                    bd[j] = 0.0; /* on a stop: the limit holds it */
                }
            }
        }
        motor_step(c, b->duty[i], t);
        b->excursion[i] = c->excursion;
        c->block_due = 1;
    }
    return -1;
}
