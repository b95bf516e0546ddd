/* Per-finger state machine and estimator: a line-by-line port of policies/state_machine.py.
 * Each float expression keeps the golden model's operation order (see psf_fw.h); comments name the
 * Python method a block mirrors. */
#include "psf_fw.h"

#define F_NAN (__builtin_nanf(""))
#define F_INF (__builtin_inff())
/* n only feeds comparisons with window sizes: saturating it keeps every comparison the Python makes
 * with its unbounded int, and avoids signed overflow in a phase that never ends. */
#define N_SATURATE 0x40000000

void psf_thresholds_default(psf_thresholds_t *th)
{
    /* field by field: a whole-struct copy of this size becomes a memcpy call, which the freestanding
     * target build does not allow */
    static const psf_thresholds_t d = PSF_THRESHOLDS_DEFAULTS;
    th->window = d.window;
    th->type_delay = d.type_delay;
    th->r_prox = d.r_prox;
    th->r_dist = d.r_dist;
    th->s_load = d.s_load;
    th->s_rigid = d.s_rigid;
    th->s_instab = d.s_instab;
    th->slope_window = d.slope_window;
    th->slope_min_dx = d.slope_min_dx;
    th->rigid_eval_tension = d.rigid_eval_tension;
    th->target_tension = d.target_tension;
    th->halt_on_soft = d.halt_on_soft;
    th->blank_excursion = d.blank_excursion;
    th->duty_close = d.duty_close;
    th->duty_preload = d.duty_preload;
    th->duty_open = d.duty_open;
    th->hold_settle = d.hold_settle;
    th->dist_extension = d.dist_extension;
    th->dist_flexion = d.dist_flexion;
    th->support_lost_fraction = d.support_lost_fraction;
    th->dist_persist = d.dist_persist;
    th->adc_min_valid = d.adc_min_valid;
    th->adc_max_valid = d.adc_max_valid;
    th->max_counts_per_tick = d.max_counts_per_tick;
    th->adc_fail_code = d.adc_fail_code;
    th->stall_duty = d.stall_duty;
    th->stall_ticks = d.stall_ticks;
    th->slack_tension = d.slack_tension;
    th->slack_excursion = d.slack_excursion;
    th->stuck_counts = d.stuck_counts;
    th->timeout_flexion = d.timeout_flexion;
    th->timeout_loading = d.timeout_loading;
    th->timeout_preload = d.timeout_preload;
    th->timeout_release = d.timeout_release;
}

/* UniformTable.__call__ */
float psf_utable_lookup(const psf_utable_t *tab, float x)
{
    const float u = (x - tab->x0) / tab->dx;
    const int32_t n = tab->n;
    int32_t i;
    float frac, a;
    /* '!(u > 0)' is 'u <= 0' for every non-NaN u; it also keeps a NaN away from the int conversion
     * (where Python's int() would raise; no reachable path feeds a NaN) */
    if (!(u > 0.0f)) {
        return tab->v[0];
    }
    if (u >= (float)(n - 1)) {
        return tab->v[n - 1];
    }
    i = (int32_t)u; /* truncation toward zero == floor for u > 0 */
    frac = u - (float)i;
    a = tab->v[i];
    return a + frac * (tab->v[i + 1] - a);
}

/* FingerStateMachine._pip_inverse: clip with Python's max/min semantics, then Horner. */
float psf_pip_inverse(const psf_tables_t *tab, float length)
{
    float m = (0.0f > length) ? 0.0f : length;          /* max(length, 0): first unless second is larger */
    float u, acc = 0.0f;
    int k;
    m = (tab->pip_inverse_l_max < m) ? tab->pip_inverse_l_max : m; /* min(m, l_max) */
    u = m * 1000.0f;
    for (k = PSF_PIP_ORDER; k >= 0; --k) {
        acc = acc * u + tab->pip_inverse[k];
    }
    return acc;
}

/* The correctly rounded IEEE square root (what numpy's float32 sqrt gives) as the FPU's instruction:
 * __builtin_sqrtf alone becomes a call to libm's sqrtf for a NaN result unless -fno-math-errno is given
 * (errno for a negative argument), so on the targets we build for the instruction is written out and the
 * core needs no libm whatever the flags. Elsewhere the builtin stays (the Makefile passes -fno-math-errno). */
static float sqrt_f32(float x)
{
    float r;
#if defined(__ARM_FP) && (__ARM_FP & 4) && !defined(__aarch64__)
    __asm__("vsqrt.f32 %0, %1" : "=t"(r) : "t"(x)); /* Cortex-M4F/M7: VSQRT.F32 */
#elif defined(__x86_64__) || (defined(__i386__) && defined(__SSE__))
    __asm__("sqrtss %1, %0" : "=x"(r) : "x"(x)); /* host builds: SSE SQRTSS */
#elif defined(__aarch64__)
    __asm__("fsqrt %s0, %s1" : "=w"(r) : "w"(x));
#else
    r = __builtin_sqrtf(x);
#endif
    return r;
}

static void fresh_estimates(psf_est_t *e)
{
    e->x_pc = F_NAN;
    e->t_pc = F_NAN;
    e->x_dc = F_NAN;
    e->t_dc = F_NAN;
    e->q1 = F_NAN;
    e->q2 = F_NAN;
    e->k_rel = F_NAN;
    e->max_local_slope = F_NAN;
    e->grasp = 0;
    e->rigid = -1;
    e->hold_baseline = F_NAN;
    e->rmse = 0.0f;
    e->local_slope = F_NAN;
    e->global_slope = F_NAN;
}

void psf_finger_reset(psf_finger_t *f)
{
    int32_t i;
    /* the scalar fields through a volatile pointer: clang merges a run of adjacent zero stores into an
     * __aeabi_memclr/memset call (-Os), which the freestanding core must not need (the nm -u gate) */
    volatile psf_finger_t *const v = f;
    v->state = PSF_IDLE;
    v->resume_state = PSF_IDLE;
    fresh_estimates(&f->est);
    v->n = 0;
    v->head = -1;
    v->have_last = false;
    v->last_tick = 0u;
    v->last_counts = 0;
    v->phase_tick = 0u;
    v->crossing_tick = 0u;
    v->contact_tick = 0u;
    v->x_lock0 = 0.0f;
    v->preload_target = 2.5f;
    v->dist_count = 0;
    v->dist_sign = 0;
    v->rigid_seen = false;
    v->t = 0.0f;
    v->x = 0.0f;
    v->last_code = 0;
    v->drove = 0u;
    v->still = 0u;
    v->same_moved = 0;
    v->x_taut = 0.0f;
    /* through volatile pointers: compilers turn a plain zeroing loop into a memset (gcc) or __aeabi_memclr
     * (clang) call, which the freestanding core must not need whatever the flags (the nm -u gate in
     * tests/test_firmware_hardening.py); a reset is rare (init, STOP), so the stores' cost does not matter */
    {
        volatile float *const bt = f->buf_t;
        volatile float *const bx = f->buf_x;
        volatile float *const br = f->buf_r;
        for (i = 0; i < PSF_RING; ++i) {
            bt[i] = 0.0f;
            bx[i] = 0.0f;
        }
        for (i = 0; i < PSF_RING_R; ++i) {
            br[i] = 0.0f;
        }
    }
}

/* ---- configuration checks (psf_cfg_t; the Python check_* functions apply the same rules) ----
 * finite without libm: x - x is 0 for every finite x and NaN for NaN and +-inf (no fast-math: see psf_fw.h) */
static bool finite(float x)
{
    return (x - x) == 0.0f;
}

static bool finite_pos(float x)
{
    return finite(x) && x > 0.0f;
}

static int utable_check(const psf_utable_t *t)
{
    int32_t i;
    if (t->n < 1 || t->v == (const float *)0) {
        return PSF_CFG_TABLE_SIZE; /* the lookup reads v[0] and v[n - 1] */
    }
    if (!finite(t->x0) || !finite_pos(t->dx)) {
        return PSF_CFG_TABLE_GRID;
    }
    for (i = 0; i < t->n; ++i) {
        if (!finite(t->v[i])) {
            return PSF_CFG_TABLE_VALUES;
        }
    }
    for (i = 1; i < t->n; ++i) {
        if (t->v[i] < t->v[i - 1]) {
            return PSF_CFG_TABLE_ORDER;
        }
    }
    return PSF_CFG_OK;
}

int psf_tables_check(const psf_tables_t *tab)
{
    int32_t k;
    /* one call per table: an initialised local array of their addresses may become a memcpy call */
    int rc = utable_check(&tab->t_free);
    rc = (rc == PSF_CFG_OK) ? utable_check(&tab->q1_free) : rc;
    rc = (rc == PSF_CFG_OK) ? utable_check(&tab->q2_free) : rc;
    rc = (rc == PSF_CFG_OK) ? utable_check(&tab->t_locked) : rc;
    rc = (rc == PSF_CFG_OK) ? utable_check(&tab->x_locked) : rc;
    if (rc != PSF_CFG_OK) {
        return rc;
    }
    for (k = 0; k <= PSF_PIP_ORDER; ++k) {
        if (!finite(tab->pip_inverse[k])) {
            return PSF_CFG_TABLE_CONSTANTS;
        }
    }
    if (!finite(tab->pip_inverse_l_max) || tab->pip_inverse_l_max < 0.0f || !finite_pos(tab->k_t) ||
        !finite(tab->initial_angle)) {
        return PSF_CFG_TABLE_CONSTANTS;
    }
    return PSF_CFG_OK;
}

int psf_thresholds_check(const psf_thresholds_t *th)
{
    if (th->window < 2 || th->window > PSF_RING_R) {
        return PSF_CFG_WINDOW; /* the residual ring holds PSF_RING_R samples */
    }
    if (th->slope_window < 1 || th->slope_window >= PSF_RING) {
        return PSF_CFG_SLOPE_WINDOW;
    }
    if (th->type_delay < 0 || th->hold_settle < 0) {
        return PSF_CFG_DELAY; /* compared with modular (unsigned) tick differences */
    }
    if (th->dist_persist < 1 || th->dist_persist > PSF_DIST_PERSIST_MAX) {
        return PSF_CFG_PERSIST;
    }
    if (!finite_pos(th->r_prox) || !finite_pos(th->r_dist) || !finite_pos(th->s_load) || !finite_pos(th->s_rigid) ||
        !finite_pos(th->s_instab) || !finite_pos(th->slope_min_dx) || !finite_pos(th->rigid_eval_tension) ||
        !finite_pos(th->target_tension) || !finite_pos(th->dist_extension) || !finite_pos(th->dist_flexion) ||
        !finite(th->blank_excursion) || th->blank_excursion < 0.0f) {
        return PSF_CFG_THRESHOLD;
    }
    if (th->s_instab >= th->s_rigid) {
        return PSF_CFG_SLOPE_ORDER;
    }
    if (!(th->support_lost_fraction > 0.0f && th->support_lost_fraction < 1.0f)) {
        return PSF_CFG_SUPPORT_FRACTION; /* also refuses NaN */
    }
    if (!(th->duty_preload > 0.0f && th->duty_preload <= th->duty_close && th->duty_close <= 1.0f &&
          th->duty_open >= -1.0f && th->duty_open < 0.0f)) {
        return PSF_CFG_DUTY;
    }
    if (th->adc_min_valid < 0 || th->adc_max_valid > PSF_ADC_MAX_CODE || th->adc_min_valid >= th->adc_max_valid) {
        return PSF_CFG_ADC_LIMITS;
    }
    if (th->max_counts_per_tick < 1) {
        return PSF_CFG_ENCODER_LIMIT;
    }
    /* the driving phases' supervision: the counters saturate at 2^30, above every accepted limit */
    if ((th->adc_fail_code >= th->adc_min_valid && th->adc_fail_code <= th->adc_max_valid) ||
        !(th->stall_duty > 0.0f && th->stall_duty <= 1.0f) || !finite_pos(th->slack_tension) ||
        !finite_pos(th->slack_excursion) || th->stall_ticks < 1 || th->stall_ticks > PSF_STALL_TICKS_MAX ||
        th->stuck_counts < 1 || th->stuck_counts > PSF_STUCK_COUNTS_MAX || th->timeout_flexion < 1 ||
        th->timeout_flexion > PSF_DIST_PERSIST_MAX || th->timeout_loading < 1 ||
        th->timeout_loading > PSF_DIST_PERSIST_MAX || th->timeout_preload < 1 ||
        th->timeout_preload > PSF_DIST_PERSIST_MAX || th->timeout_release < 1 ||
        th->timeout_release > PSF_DIST_PERSIST_MAX) {
        return PSF_CFG_SUPERVISION;
    }
    return PSF_CFG_OK;
}

int psf_finger_check(const psf_tables_t *tab, const psf_thresholds_t *th, float cal_slope, float cal_intercept,
                     float metres_per_count)
{
    int rc;
    if (tab == (const psf_tables_t *)0 || th == (const psf_thresholds_t *)0) {
        return PSF_CFG_MISSING; /* no tables (psf_tables_channel of a channel the hand lacks) */
    }
    rc = psf_tables_check(tab);
    if (rc == PSF_CFG_OK) {
        rc = psf_thresholds_check(th);
    }
    if (rc == PSF_CFG_OK && (!finite_pos(cal_slope) || !finite(cal_intercept))) {
        rc = PSF_CFG_CALIBRATION; /* eq. (3): tension rises with the code */
    }
    if (rc == PSF_CFG_OK && !finite_pos(metres_per_count)) {
        rc = PSF_CFG_METRES_PER_COUNT;
    }
    return rc;
}

int psf_finger_init(psf_finger_t *f, const psf_tables_t *tab, const psf_thresholds_t *th, float cal_slope,
                    float cal_intercept, float metres_per_count)
{
    const int rc = psf_finger_check(tab, th, cal_slope, cal_intercept, metres_per_count);
    if (rc != PSF_CFG_OK) {
        return rc; /* the finger is left as it was */
    }
    f->tab = tab;
    f->th = th;
    f->cal_a = cal_slope;
    f->cal_b = cal_intercept;
    f->mpc = metres_per_count;
    f->r_prox2 = th->r_prox * th->r_prox;
    f->r_dist2 = th->r_dist * th->r_dist;
    f->inv_window = 1.0f / (float)th->window;
    psf_finger_reset(f);
    return 0;
}

void psf_finger_set_preload(psf_finger_t *f, float tension)
{
    f->preload_target = tension;
}

/* ring index of the sample k ticks before the newest (_ago); head in [0, PSF_RING), k in [0, PSF_RING) */
static uint32_t ago(const psf_finger_t *f, int32_t k)
{
    return (uint32_t)(f->head - k + PSF_RING) % (uint32_t)PSF_RING;
}

/* PSF_RING_R divides PSF_RING, so the residual ring shares the head: slot (head - k) mod PSF_RING_R */
static uint32_t ago_r(const psf_finger_t *f, int32_t k)
{
    return (uint32_t)(f->head - k + PSF_RING) % (uint32_t)PSF_RING_R;
}

static void push(psf_finger_t *f, float t, float x, float r)
{
    f->head = (f->head + 1) % PSF_RING;
    f->buf_t[f->head] = t;
    f->buf_x[f->head] = x;
    f->buf_r[(uint32_t)f->head % (uint32_t)PSF_RING_R] = r;
    if (f->n < N_SATURATE) {
        f->n += 1;
    }
}

static void emit(psf_tick_out_t *out, uint32_t tick, psf_event_t ev)
{
    if (out->n_events < PSF_MAX_EVENTS) {
        out->events[out->n_events].tick = tick;
        out->events[out->n_events].event = ev;
        out->n_events += 1u;
    }
}

/* _rmse2: mean square of the window's residuals minus its first one, summed oldest to newest */
static float rmse2(const psf_finger_t *f)
{
    const int32_t w = f->th->window;
    const float first = f->buf_r[ago_r(f, w - 1)];
    float acc = 0.0f;
    int32_t k;
    for (k = w - 1; k >= 0; --k) {
        const float d = f->buf_r[ago_r(f, k)] - first;
        acc = acc + d * d;
    }
    return acc * f->inv_window;
}

/* _local_slope; returns false where the Python returns None */
static bool local_slope(const psf_finger_t *f, float *slope)
{
    const int32_t w = f->th->slope_window;
    uint32_t i0;
    float dx;
    if (f->n <= w) {
        return false;
    }
    i0 = ago(f, w);
    dx = f->x - f->buf_x[i0];
    if (dx < f->th->slope_min_dx) {
        return false;
    }
    *slope = (f->t - f->buf_t[i0]) / dx;
    return true;
}

/* _enter */
static void enter(psf_finger_t *f, psf_state_t s, uint32_t tick)
{
    f->state = s;
    f->phase_tick = tick;
    if (s == PSF_PRELOAD) {
        f->n = 0; /* its timeout's tick count (supervise) */
    }
    if (s == PSF_FREE_FLEXION || s == PSF_PRELOAD) {
        f->x_taut = f->x; /* a flexing run starts: the slack rule measures from here */
    }
    if (s == PSF_FREE_FLEXION || s == PSF_DISTAL_SEARCH || s == PSF_LOADING) {
        f->n = 0;
    }
    if (s == PSF_HOLD || s == PSF_HALTED_SOFT) {
        /* both states watch for disturbances: each starts with a fresh baseline and counter */
        f->dist_count = 0;
        f->dist_sign = 0;
        f->est.hold_baseline = F_NAN;
    }
}

static void start_loading(psf_finger_t *f, uint32_t tick)
{
    enter(f, PSF_LOADING, tick);
    f->est.max_local_slope = -F_INF;
}

static float free_flexion(psf_finger_t *f, float t, float x, uint32_t tick, psf_tick_out_t *out)
{
    const psf_thresholds_t *th = f->th;
    const float r = t - psf_utable_lookup(&f->tab->t_free, x);
    push(f, t, x, r);
    if (x >= th->blank_excursion && f->n >= th->window) {
        const float m2 = rmse2(f);
        f->est.rmse = sqrt_f32(m2);
        if (m2 > f->r_prox2) {
            uint32_t mid;
            f->crossing_tick = tick;
            mid = ago(f, th->window / 2);
            f->est.x_pc = f->buf_x[mid];
            f->est.t_pc = f->buf_t[mid];
            f->contact_tick = tick - (uint32_t)(th->window / 2); /* modular: may wrap below 0 */
            emit(out, tick, PSF_EV_CONTACT_CROSSING);
            enter(f, PSF_CONTACT_CHECK, tick);
        }
    }
    return th->duty_close;
}

static float contact_check(psf_finger_t *f, float t, float x, uint32_t tick, psf_tick_out_t *out)
{
    const psf_thresholds_t *th = f->th;
    float dx, slope;
    if ((uint32_t)(tick - f->crossing_tick) < (uint32_t)th->type_delay) { /* type_delay >= 0 (init) */
        return th->duty_close;
    }
    dx = x - f->est.x_pc;
    slope = (dx > 0.0f) ? (t - f->est.t_pc) / dx : F_INF;
    f->est.global_slope = slope;
    if (slope < th->s_load) {
        emit(out, f->contact_tick, PSF_EV_PROXIMAL_CONTACT);
        f->est.grasp = 1;
        f->est.q1 = psf_utable_lookup(&f->tab->q1_free, f->est.x_pc);
        f->x_lock0 = psf_utable_lookup(&f->tab->x_locked, f->est.t_pc);
        enter(f, PSF_DISTAL_SEARCH, tick);
    } else {
        emit(out, f->contact_tick, PSF_EV_DISTAL_CONTACT);
        f->est.grasp = 2;
        /* distal-only: the contact sample is the distal contact; angles from the free reference */
        f->est.x_dc = f->est.x_pc;
        f->est.t_dc = f->est.t_pc;
        f->est.x_pc = F_NAN;
        f->est.t_pc = F_NAN;
        f->est.q1 = psf_utable_lookup(&f->tab->q1_free, f->est.x_dc);
        f->est.q2 = psf_utable_lookup(&f->tab->q2_free, f->est.x_dc);
        start_loading(f, tick);
    }
    return th->duty_close;
}

static float distal_search(psf_finger_t *f, float t, float x, uint32_t tick, psf_tick_out_t *out)
{
    const psf_thresholds_t *th = f->th;
    const float r = t - psf_utable_lookup(&f->tab->t_locked, f->x_lock0 + (x - f->est.x_pc));
    push(f, t, x, r);
    if (f->n >= th->window) {
        const float m2 = rmse2(f);
        f->est.rmse = sqrt_f32(m2);
        if (m2 > f->r_dist2) {
            const uint32_t mid = ago(f, th->window / 2);
            float d_pip;
            f->est.x_dc = f->buf_x[mid];
            f->est.t_dc = f->buf_t[mid];
            emit(out, tick - (uint32_t)(th->window / 2), PSF_EV_DISTAL_CONTACT);
            /* eq. (10): excursion that went into PIP motion; eq. (11): the PIP angle */
            d_pip = (f->est.x_dc - f->est.x_pc) - (f->est.t_dc - f->est.t_pc) / f->tab->k_t;
            f->est.q2 = psf_utable_lookup(&f->tab->q2_free, f->est.x_pc) + psf_pip_inverse(f->tab, d_pip);
            start_loading(f, tick);
            return th->duty_close;
        }
    }
    if (t >= th->target_tension) {
        /* a soft object can bend the profile too gently for R_dist: never squeeze past the target */
        emit(out, tick, PSF_EV_TARGET_REACHED);
        enter(f, PSF_HOLD, tick);
        return 0.0f;
    }
    return th->duty_close;
}

static float loading(psf_finger_t *f, float t, float x, uint32_t tick, psf_tick_out_t *out)
{
    const psf_thresholds_t *th = f->th;
    float dx, slope;
    push(f, t, x, 0.0f);
    dx = x - f->est.x_dc;
    if (dx > 0.0f) {
        f->est.global_slope = (t - f->est.t_dc) / dx;
        f->est.k_rel = f->est.global_slope;
    }
    if (local_slope(f, &slope)) {
        f->est.local_slope = slope;
        if (slope > f->est.max_local_slope) {
            f->est.max_local_slope = slope;
        }
        if (slope > th->s_rigid && !f->rigid_seen) {
            f->rigid_seen = true;
            f->est.rigid = 1;
            emit(out, tick, PSF_EV_RIGID);
        }
        if (slope < th->s_instab) {
            emit(out, tick, PSF_EV_UNSTABLE);
            enter(f, PSF_HALTED_UNSTABLE, tick);
            return 0.0f;
        }
    }
    if (!f->rigid_seen && f->est.rigid != 0 && t - f->est.t_dc >= th->rigid_eval_tension) {
        f->est.rigid = 0;
        emit(out, tick, PSF_EV_SOFT);
        if (th->halt_on_soft) {
            enter(f, PSF_HALTED_SOFT, tick);
            return 0.0f;
        }
    }
    if (t >= th->target_tension) {
        emit(out, tick, PSF_EV_TARGET_REACHED);
        enter(f, PSF_HOLD, tick);
        return 0.0f;
    }
    return th->duty_close;
}

static void watch_disturbance(psf_finger_t *f, float t, uint32_t tick, psf_tick_out_t *out)
{
    const psf_thresholds_t *th = f->th;
    float base;
    int32_t sign = 0;
    if ((uint32_t)(tick - f->phase_tick) < (uint32_t)th->hold_settle) { /* hold_settle >= 0 (init) */
        return;
    }
    if (f->est.hold_baseline != f->est.hold_baseline) { /* isnan */
        f->est.hold_baseline = t;
        return;
    }
    base = f->est.hold_baseline;
    if (t < base * th->support_lost_fraction) {
        sign = -2;
    } else if (t > base + th->dist_extension) {
        sign = 1;
    } else if (t < base - th->dist_flexion) {
        sign = -1;
    }
    if (sign != 0 && sign == f->dist_sign) {
        /* saturated (a disturbance may last longer than 2^31 ticks); dist_persist < N_SATURATE (init),
         * so the '== dist_persist' test below fires exactly as with the Python's unbounded int */
        if (f->dist_count < N_SATURATE) {
            f->dist_count += 1;
        }
    } else {
        f->dist_count = (sign != 0) ? 1 : 0;
        f->dist_sign = sign;
    }
    if (sign != 0 && f->dist_count == th->dist_persist) {
        const psf_event_t kind = (sign == 1) ? PSF_EV_FORCED_EXTENSION
                                 : (sign == -1) ? PSF_EV_FORCED_FLEXION : PSF_EV_SUPPORT_LOST;
        emit(out, tick - (uint32_t)th->dist_persist + 1u, kind);
    }
}

/* STOP: back to IDLE with fresh buffers, keeping this tick as the input-continuity reference */
static void stop(psf_finger_t *f, uint32_t tick, int32_t counts)
{
    psf_finger_reset(f);
    f->have_last = true;
    f->last_tick = tick;
    f->last_counts = counts;
}

/* FingerStateMachine._supervise: the fault rules of the motor-driving phases (stall, slack, stuck ADC,
 * timeouts), in its order, on the state after the commands and the pause; PSF_EV_NONE while none fires.
 * dcount: counts since the previous sample (|dcount| <= max_counts_per_tick here); same_code: its code was
 * this one. The counters saturate at N_SATURATE, above every limit they are compared with. */
static psf_event_t supervise(psf_finger_t *f, float t, float x, int64_t dcount, bool same_code)
{
    const psf_thresholds_t *th = f->th;
    const psf_state_t s = f->state;
    bool flexing;
    int32_t limit = -1;
    if (!(s == PSF_FREE_FLEXION || s == PSF_CONTACT_CHECK || s == PSF_DISTAL_SEARCH || s == PSF_LOADING ||
          s == PSF_PRELOAD || s == PSF_RELEASE)) {
        f->still = 0u;
        f->same_moved = 0;
        return PSF_EV_NONE;
    }
    flexing = s != PSF_RELEASE;
    /* the motor got a duty on the previous tick and the spool did not turn (RELEASE: the grasp layer's
     * release_timeout owns a spool that will not pay out) */
    if (flexing && (f->drove & 1u) != 0u && dcount == 0) {
        if (f->still < 255u) {
            f->still += 1u;
        }
    } else {
        f->still = 0u;
    }
    if ((int32_t)f->still >= th->stall_ticks) {
        return PSF_EV_FAULT_MOTOR_STALL;
    }
    if (flexing) {
        const bool taut = t >= th->slack_tension;
        if (taut) {
            f->x_taut = x;
        } else if (x - f->x_taut > th->slack_excursion) {
            return PSF_EV_FAULT_TENDON_SLACK;
        }
        /* past the blank excursion only, as the contact search (the break-away plateau before it) */
        if (same_code && taut && (f->drove & 2u) != 0u && x >= th->blank_excursion) {
            const int64_t sum = (int64_t)f->same_moved + (dcount < 0 ? -dcount : dcount);
            f->same_moved = (int16_t)((sum < 32767) ? sum : 32767);
        } else {
            f->same_moved = 0;
        }
        if ((int32_t)f->same_moved > th->stuck_counts) {
            return PSF_EV_FAULT_ADC_STUCK;
        }
    }
    if (s == PSF_FREE_FLEXION || s == PSF_DISTAL_SEARCH) {
        limit = th->timeout_flexion;
    } else if (s == PSF_LOADING) {
        limit = th->timeout_loading;
    } else if (s == PSF_PRELOAD) {
        limit = th->timeout_preload;
    } else if (s == PSF_RELEASE) {
        limit = th->timeout_release;
    }
    if (limit >= 0 && f->n >= limit) { /* n: ticks the phase ran before this one; CONTACT_CHECK: no limit */
        return PSF_EV_FAULT_TIMEOUT;
    }
    if ((s == PSF_PRELOAD || s == PSF_RELEASE) && f->n < N_SATURATE) {
        f->n += 1; /* no ring pushes in these phases: their ticks are counted here */
    }
    return PSF_EV_NONE;
}

void psf_finger_step(psf_finger_t *f, int32_t code, int32_t counts, uint32_t tick, psf_command_t command,
                     bool pause, psf_tick_out_t *out)
{
    const psf_thresholds_t *th = f->th;
    psf_event_t fault = PSF_EV_NONE;
    psf_state_t s;
    float t, x, duty;
    int64_t jump, dcount;
    bool same_code;

    out->n_events = 0u;
    /* this sample against the previous one, for the supervision of the driving phases (supervise) */
    dcount = f->have_last ? (int64_t)counts - (int64_t)f->last_counts : 0;
    same_code = f->have_last && code == (int32_t)f->last_code;
    f->last_code = (int16_t)((code < -32768) ? -32768 : ((code > 32767) ? 32767 : code));
    /* ---- input validation (any state): faults switch the motor off */
    jump = (int64_t)counts - (int64_t)f->last_counts; /* 64-bit: no overflow for any pair of counts */
    if (jump < 0) {
        jump = -jump;
    }
    if (code == th->adc_fail_code) { /* the HAL's failed read (sensor dropout): not a code at all */
        fault = PSF_EV_FAULT_SENSOR_DROPOUT;
    } else if (code < th->adc_min_valid || code > th->adc_max_valid) {
        fault = PSF_EV_FAULT_ADC_RANGE;
    } else if (f->have_last && (uint32_t)(tick - f->last_tick) != 1u) { /* UINT32_MAX -> 0 is no gap */
        fault = PSF_EV_FAULT_TICK_GAP;
    } else if (f->have_last && jump > (int64_t)th->max_counts_per_tick) {
        fault = PSF_EV_FAULT_ENCODER_JUMP;
    }
    f->have_last = true;
    f->last_tick = tick;
    f->last_counts = counts;
    if (fault != PSF_EV_NONE && f->state != PSF_FAULT) {
        f->state = PSF_FAULT;
        emit(out, tick, fault);
    }
    if (f->state == PSF_FAULT) {
        f->drove = 0u;
        if (command == PSF_CMD_STOP) {
            stop(f, tick, counts);
        }
        out->duty = 0.0f;
        out->state = f->state;
        return;
    }

    t = f->cal_a * (float)code + f->cal_b;
    x = (float)counts * f->mpc;
    f->t = t;
    f->x = x;

    /* ---- commands and pause */
    if (command == PSF_CMD_STOP) {
        stop(f, tick, counts);
        out->duty = 0.0f;
        out->state = f->state;
        return;
    }
    if (command == PSF_CMD_OPEN) {
        if (f->state != PSF_RELEASE) {
            f->n = 0; /* RELEASE's timeout counts from here */
        }
        f->state = PSF_RELEASE;
    } else if (command == PSF_CMD_START && (f->state == PSF_IDLE || f->state == PSF_HOLD ||
                                            f->state == PSF_HALTED_SOFT || f->state == PSF_HALTED_UNSTABLE)) {
        fresh_estimates(&f->est);
        f->rigid_seen = false;
        enter(f, PSF_FREE_FLEXION, tick);
        emit(out, tick, PSF_EV_STARTED);
    } else if (command == PSF_CMD_PRELOAD && f->state == PSF_IDLE) {
        enter(f, PSF_PRELOAD, tick);
    }
    if (pause && f->state != PSF_PAUSED && f->state != PSF_IDLE && f->state != PSF_RELEASE) {
        f->resume_state = f->state;
        f->state = PSF_PAUSED;
        emit(out, tick, PSF_EV_PAUSED);
    } else if (!pause && f->state == PSF_PAUSED) {
        f->state = f->resume_state;
        emit(out, tick, PSF_EV_RESUMED);
    }
    fault = supervise(f, t, x, dcount, same_code);
    if (fault != PSF_EV_NONE) { /* the driving phase's rules (issue 12): motor off at once */
        f->state = PSF_FAULT;
        f->drove = 0u;
        emit(out, tick, fault);
        out->duty = 0.0f;
        out->state = f->state;
        return;
    }

    s = f->state;
    duty = 0.0f;
    switch (s) {
    case PSF_FREE_FLEXION:
        duty = free_flexion(f, t, x, tick, out);
        break;
    case PSF_CONTACT_CHECK:
        duty = contact_check(f, t, x, tick, out);
        break;
    case PSF_DISTAL_SEARCH:
        duty = distal_search(f, t, x, tick, out);
        break;
    case PSF_LOADING:
        duty = loading(f, t, x, tick, out);
        break;
    case PSF_HOLD:
    case PSF_HALTED_SOFT:
        watch_disturbance(f, t, tick, out);
        break;
    case PSF_PRELOAD:
        if (t >= f->preload_target) {
            enter(f, PSF_HOLD, tick);
            emit(out, tick, PSF_EV_PRELOADED);
        } else {
            duty = th->duty_preload;
        }
        break;
    case PSF_RELEASE:
        if (x <= 0.0f) {
            enter(f, PSF_IDLE, tick);
            emit(out, tick, PSF_EV_RELEASED);
        } else {
            duty = th->duty_open;
        }
        break;
    case PSF_IDLE:
    case PSF_HALTED_UNSTABLE:
    case PSF_PAUSED:
    case PSF_FAULT:
    default:
        break; /* motor off (the gearbox holds the spool) */
    }
    f->drove = (uint8_t)((((duty < 0.0f) ? -duty : duty) >= th->stall_duty ? 1u : 0u) |
                         (duty >= th->stall_duty ? 2u : 0u));
    out->duty = duty;
    out->state = f->state;
}
