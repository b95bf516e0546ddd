/* Hand level: five PSF channels (index, middle, ring, little, thumb IP), the thumb CMC rotation, the
 * contact-pause coordinator (psf_hand_step) and the grasp layer on top of it (psf_hand_grasp_step:
 * opposition, close, load, ready/lift, holding, release); a port of policies/coordinator.py
 * (HandCoordinator.step and .grasp_step), same order of steps. The rules are in that module's docstring. */
#include "psf_fw.h"

static const psf_grasp_config_t GRASP_DEFAULTS = PSF_GRASP_CONFIG_DEFAULTS;

/* Struct copies field by field and zeroing loops through volatile pointers: compilers make memcpy/memset
 * calls of whole-struct assignments (clang at -O0) and of zeroing loops (gcc -Os, clang -O2: memset,
 * __aeabi_memclr), which the freestanding core must not need whatever the flags (the nm -u gate). */
static void copy_grasp_config(psf_grasp_config_t *d, const psf_grasp_config_t *s)
{
    int32_t k;
    for (k = 0; k < 2; ++k) {
        d->type[k].cmc_target = s->type[k].cmc_target;
        d->type[k].channels = s->type[k].channels;
        d->type[k].min_channels = s->type[k].min_channels;
    }
    d->cmc_open_target = s->cmc_open_target;
    d->cmc_tolerance = s->cmc_tolerance;
    d->cmc_dwell = s->cmc_dwell;
    d->oppose_timeout = s->oppose_timeout;
    d->close_timeout = s->close_timeout;
    d->load_timeout = s->load_timeout;
    d->release_timeout = s->release_timeout;
    d->drop_count = s->drop_count;
    d->stop_on_fault = s->stop_on_fault;
}

static void copy_est(psf_est_t *d, const psf_est_t *s)
{
    d->x_pc = s->x_pc;
    d->t_pc = s->t_pc;
    d->x_dc = s->x_dc;
    d->t_dc = s->t_dc;
    d->q1 = s->q1;
    d->q2 = s->q2;
    d->k_rel = s->k_rel;
    d->max_local_slope = s->max_local_slope;
    d->grasp = s->grasp;
    d->rigid = s->rigid;
    d->hold_baseline = s->hold_baseline;
    d->rmse = s->rmse;
    d->local_slope = s->local_slope;
    d->global_slope = s->global_slope;
}

/* the five channels' flags to false (volatile: see above) */
static void clear_flags(bool *flags)
{
    volatile bool *const v = flags;
    int32_t i;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        v[i] = false;
    }
}

static void grasp_reset(psf_grasp_t *g)
{
    volatile bool *const lost = g->lost;
    volatile bool *const touched = g->touched;
    volatile bool *const support_lost = g->support_lost;
    volatile psf_command_t *const pending = g->pending;
    int32_t i;
    g->phase = PSF_PHASE_IDLE;
    g->type = PSF_GRASP_NONE;
    g->phase_tick = 0u;
    g->dwell = 0;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        lost[i] = false;
        touched[i] = false;
        support_lost[i] = false;
        pending[i] = PSF_CMD_NONE;
    }
}

/* cmc_gain: duty per count of error, finite > 0; cmc_max_duty: a duty, in (0, 1] (also refuses NaN) */
static bool cmc_valid(float gain, float max_duty)
{
    return (gain - gain) == 0.0f && gain > 0.0f && max_duty > 0.0f && max_duty <= 1.0f;
}

int psf_hand_init(psf_hand_t *h, const psf_hand_config_t *cfg)
{
    int32_t i;
    int rc;
    /* every channel checked before any is touched: a refused config leaves the hand as it was */
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        rc = psf_finger_check(cfg->tab[i], cfg->th, cfg->cal_slope[i], cfg->cal_intercept[i], cfg->metres_per_count);
        if (rc != PSF_CFG_OK) {
            return rc;
        }
    }
    if (!cmc_valid(cfg->cmc_gain, cfg->cmc_max_duty)) {
        return PSF_CFG_CMC;
    }
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        (void)psf_finger_init(&h->finger[i], cfg->tab[i], cfg->th, cfg->cal_slope[i], cfg->cal_intercept[i],
                              cfg->metres_per_count); /* checked above */
        h->active[i] = false;
        h->contacted[i] = false;
    }
    h->first = -1;
    h->released = false;
    h->cmc_gain = cfg->cmc_gain;
    h->cmc_max_duty = cfg->cmc_max_duty;
    copy_grasp_config(&h->grasp.cfg, &GRASP_DEFAULTS);
    grasp_reset(&h->grasp);
    return 0;
}

int psf_hand_set_thresholds(psf_hand_t *h, int32_t channel, const psf_thresholds_t *th)
{
    psf_finger_t *f;
    if (channel < 0 || channel >= PSF_N_FINGERS) {
        return PSF_CFG_MISSING;
    }
    f = &h->finger[channel];
    return psf_finger_init(f, f->tab, th, f->cal_a, f->cal_b, f->mpc); /* a refusal leaves the finger as it was */
}

bool psf_hand_pause_for(const psf_hand_t *h, int32_t i)
{
    return h->first >= 0 && !h->released && i == h->first;
}

/* HandCoordinator._update: bookkeeping from this tick's finger outputs (pauses apply from the next tick,
 * because a finger's contact is an output of the same step that takes its pause input). */
static void coordinate(psf_hand_t *h, const psf_hand_out_t *out)
{
    int32_t i;
    uint32_t k;
    bool any_active = false, all_contacted = true;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        const psf_tick_out_t *o = &out->finger[i];
        for (k = 0u; k < o->n_events; ++k) {
            const psf_event_t e = o->events[k].event;
            if (e == PSF_EV_STARTED) {
                h->active[i] = true;
                h->contacted[i] = false;
            } else if ((e == PSF_EV_PROXIMAL_CONTACT || e == PSF_EV_DISTAL_CONTACT) && h->active[i]) {
                h->contacted[i] = true;
                if (h->first < 0) {
                    h->first = i; /* ties within one tick: the lowest channel */
                }
            }
        }
        if (o->state == PSF_FAULT || o->state == PSF_IDLE || o->state == PSF_RELEASE) {
            h->active[i] = false;
            h->contacted[i] = false;
        }
    }
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        any_active = any_active || h->active[i];
        if (h->active[i] && !h->contacted[i]) {
            all_contacted = false;
        }
    }
    if (!any_active) {
        h->first = -1; /* the grasp is over: the next STARTED begins a new one */
        h->released = false;
    } else if (h->first >= 0 && !h->released && (!h->active[h->first] || all_contacted)) {
        h->released = true;
    }
}

/* Thumb CMC rotation: proportional position loop, saturated (Python min/max semantics). */
static float cmc_duty(const psf_hand_t *h, const psf_hand_in_t *in)
{
    float d, m;
    if (!in->cmc_enable) {
        return 0.0f;
    }
    /* float32 difference of the two positions (exact below 2^24 counts; no 64-bit int-to-float helper) */
    d = h->cmc_gain * ((float)in->cmc_target - (float)in->cmc_counts);
    m = h->cmc_max_duty;
    d = (-m > d) ? -m : d;
    d = (m < d) ? m : d;
    return d;
}

void psf_hand_step(psf_hand_t *h, const psf_hand_in_t *in, psf_hand_out_t *out)
{
    int32_t i;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        out->pause[i] = psf_hand_pause_for(h, i);
    }
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        psf_finger_step(&h->finger[i], in->code[i], in->counts[i], in->tick, in->command[i], out->pause[i],
                        &out->finger[i]);
        copy_est(&out->est[i], &h->finger[i].est);
    }
    coordinate(h, out);
    out->cmc_duty = cmc_duty(h, in);
}

/* ======================================================================== grasp layer */
void psf_grasp_config_default(psf_grasp_config_t *g)
{
    copy_grasp_config(g, &GRASP_DEFAULTS);
}

static int32_t popcount5(uint32_t m)
{
    int32_t i, n = 0;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        n += (int32_t)((m >> (uint32_t)i) & 1u);
    }
    return n;
}

/* GraspConfig.__post_init__'s checks, one psf_cfg_t code per rule. */
int psf_grasp_config_check(const psf_grasp_config_t *g)
{
    int32_t k;
    for (k = 0; k < 2; ++k) {
        const psf_grasp_type_config_t *t = &g->type[k];
        if (t->channels == 0u || (t->channels & ~0x1Fu) != 0u || (t->channels & (1u << PSF_THUMB_IP)) == 0u) {
            return PSF_CFG_GRASP_CHANNELS;
        }
        if (t->min_channels < 1 || t->min_channels > popcount5(t->channels)) {
            return PSF_CFG_GRASP_MIN_CHANNELS;
        }
    }
    if (g->cmc_tolerance < 0) {
        return PSF_CFG_GRASP_TOLERANCE;
    }
    if (g->cmc_dwell < 1) {
        return PSF_CFG_GRASP_DWELL;
    }
    if (g->oppose_timeout < 1 || g->close_timeout < 1 || g->load_timeout < 1 || g->release_timeout < 1) {
        return PSF_CFG_GRASP_TIMEOUT;
    }
    if (g->drop_count < 1) {
        return PSF_CFG_GRASP_DROP;
    }
    return PSF_CFG_OK;
}

int psf_hand_set_grasp_config(psf_hand_t *h, const psf_grasp_config_t *g)
{
    const int rc = psf_grasp_config_check(g);
    if (rc != PSF_CFG_OK) {
        return rc;
    }
    copy_grasp_config(&h->grasp.cfg, g);
    grasp_reset(&h->grasp);
    return 0;
}

static const psf_grasp_type_config_t *grasp_type_cfg(const psf_grasp_t *g)
{
    return &g->cfg.type[g->type == PSF_GRASP_POWER ? 0 : 1];
}

static bool takes_part(const psf_grasp_t *g, int32_t i)
{
    return ((grasp_type_cfg(g)->channels >> (uint32_t)i) & 1u) != 0u;
}

static void hand_event(psf_grasp_out_t *out, uint32_t tick, psf_hand_event_t e, int32_t arg)
{
    if (out->n_events < (uint32_t)PSF_MAX_HAND_EVENTS) {
        out->events[out->n_events].tick = tick;
        out->events[out->n_events].event = e;
        out->events[out->n_events].arg = arg;
        out->n_events++;
    }
}

static void enter_phase(psf_grasp_t *g, psf_phase_t p, uint32_t tick)
{
    g->phase = p;
    g->phase_tick = tick;
    if (p == PSF_PHASE_IDLE) {
        g->type = PSF_GRASP_NONE;
    }
}

static void set_all(psf_command_t *cmds, psf_command_t c)
{
    volatile psf_command_t *const v = cmds; /* gcc -Os makes the plain loop a memset call */
    int32_t i;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        v[i] = c;
    }
}

/* RELEASE entered: OPEN to all five channels (into cmds: this tick's or the pending ones). */
static void begin_release(psf_grasp_t *g, uint32_t tick, psf_command_t *cmds)
{
    enter_phase(g, PSF_PHASE_RELEASE, tick);
    set_all(cmds, PSF_CMD_OPEN);
}

static int64_t abs_diff(int32_t a, int32_t b)
{
    const int64_t d = (int64_t)a - (int64_t)b;
    return d < 0 ? -d : d;
}

/* ticks in the phase, modulo 2^32 (a wrap inside a phase changes nothing); timeout >= 1 (config check) */
static bool elapsed(const psf_grasp_t *g, uint32_t tick, int32_t timeout)
{
    return (uint32_t)(tick - g->phase_tick) >= (uint32_t)timeout;
}

static bool has_event(const psf_tick_out_t *o, psf_event_t e1, psf_event_t e2)
{
    uint32_t k;
    for (k = 0u; k < o->n_events; ++k) {
        if (o->events[k].event == e1 || o->events[k].event == e2) {
            return true;
        }
    }
    return false;
}

/* Rule 1: the host's command, into this tick's finger commands. */
static void host_command(psf_grasp_t *g, const psf_grasp_in_t *in, psf_command_t *cmds, psf_grasp_out_t *out)
{
    const psf_hand_command_t c = in->command;
    if (c == PSF_HCMD_STOP) {
        enter_phase(g, PSF_PHASE_IDLE, in->tick);
        set_all(cmds, PSF_CMD_STOP);
        hand_event(out, in->tick, PSF_HEV_STOPPED, -1);
    } else if (c == PSF_HCMD_RELEASE) {
        if (g->phase == PSF_PHASE_FAULT) { /* a faulted hand moves nothing before the host's STOP */
            hand_event(out, in->tick, PSF_HEV_REJECTED, (int32_t)c);
        } else if (g->phase != PSF_PHASE_RELEASE) {
            begin_release(g, in->tick, cmds);
        }
    } else if (c == PSF_HCMD_GRASP_POWER || c == PSF_HCMD_GRASP_TRIPOD) {
        if (g->phase == PSF_PHASE_IDLE) {
            g->type = c == PSF_HCMD_GRASP_POWER ? PSF_GRASP_POWER : PSF_GRASP_TRIPOD;
            enter_phase(g, PSF_PHASE_OPPOSE, in->tick);
            g->dwell = 0;
            clear_flags(g->lost);
            clear_flags(g->touched);
            clear_flags(g->support_lost);
            hand_event(out, in->tick, PSF_HEV_GRASP_STARTED, (int32_t)g->type);
        } else {
            hand_event(out, in->tick, PSF_HEV_REJECTED, (int32_t)c);
        }
    } else if (c == PSF_HCMD_LIFTED) {
        if (g->phase == PSF_PHASE_READY) {
            enter_phase(g, PSF_PHASE_HOLDING, in->tick);
            clear_flags(g->support_lost);
            hand_event(out, in->tick, PSF_HEV_LIFT_CONFIRMED, -1);
        } else {
            hand_event(out, in->tick, PSF_HEV_REJECTED, (int32_t)c);
        }
    }
}

/* Rule 2: thumb opposition on this tick's CMC encoder. */
static void oppose(psf_grasp_t *g, const psf_grasp_in_t *in, psf_command_t *cmds, psf_grasp_out_t *out)
{
    int32_t i;
    if (abs_diff(in->cmc_counts, grasp_type_cfg(g)->cmc_target) <= (int64_t)g->cfg.cmc_tolerance) {
        g->dwell++;
    } else {
        g->dwell = 0;
    }
    if (g->dwell >= g->cfg.cmc_dwell) {
        enter_phase(g, PSF_PHASE_CLOSE, in->tick);
        for (i = 0; i < PSF_N_FINGERS; ++i) {
            cmds[i] = takes_part(g, i) ? PSF_CMD_START : PSF_CMD_STOP;
        }
        hand_event(out, in->tick, PSF_HEV_OPPOSED, -1);
    } else if (elapsed(g, in->tick, g->cfg.oppose_timeout)) {
        hand_event(out, in->tick, PSF_HEV_OPPOSE_TIMEOUT, -1);
        begin_release(g, in->tick, cmds);
    }
}

/* Rule 4: transitions from the fingers' outputs of this tick (commands they need go out next tick). */
static void after_fingers(psf_grasp_t *g, const psf_grasp_in_t *in, psf_grasp_out_t *out)
{
    const uint32_t tick = in->tick;
    const psf_tick_out_t *f = out->hand.finger;
    int32_t i, remaining = 0, marked = 0, need;
    bool all;
    if (g->cfg.stop_on_fault && g->phase != PSF_PHASE_IDLE && g->phase != PSF_PHASE_FAULT) {
        /* issue 12: a faulted finger stops the grasp: this tick's duties and the CMC's are 0, the others get
         * STOP (a faulted one stays FAULT, so that the host sees which and why until its STOP) */
        for (i = 0; i < PSF_N_FINGERS && f[i].state != PSF_FAULT; ++i) {
        }
        if (i < PSF_N_FINGERS) {
            int32_t j;
            hand_event(out, tick, PSF_HEV_FAULT_STOP, i);
            for (j = 0; j < PSF_N_FINGERS; ++j) {
                out->hand.finger[j].duty = 0.0f;
                g->pending[j] = (f[j].state == PSF_FAULT) ? PSF_CMD_NONE : PSF_CMD_STOP;
            }
            out->hand.cmc_duty = 0.0f;
            enter_phase(g, PSF_PHASE_FAULT, tick);
            return;
        }
    }
    if (g->phase == PSF_PHASE_CLOSE || g->phase == PSF_PHASE_LOAD || g->phase == PSF_PHASE_READY ||
        g->phase == PSF_PHASE_HOLDING) {
        for (i = 0; i < PSF_N_FINGERS; ++i) {
            if (takes_part(g, i) && !g->lost[i] && (f[i].state == PSF_FAULT || f[i].state == PSF_HALTED_UNSTABLE)) {
                g->lost[i] = true;
                hand_event(out, tick, PSF_HEV_CHANNEL_LOST, i);
            }
        }
        for (i = 0; i < PSF_N_FINGERS; ++i) {
            remaining += (takes_part(g, i) && !g->lost[i]) ? 1 : 0;
        }
        if (g->phase != PSF_PHASE_HOLDING &&
            (g->lost[PSF_THUMB_IP] || remaining < grasp_type_cfg(g)->min_channels)) {
            hand_event(out, tick, PSF_HEV_ABORTED, -1);
            begin_release(g, tick, g->pending);
            return;
        }
        if (g->phase == PSF_PHASE_CLOSE) {
            all = true;
            for (i = 0; i < PSF_N_FINGERS; ++i) {
                if (takes_part(g, i)) {
                    if (has_event(&f[i], PSF_EV_PROXIMAL_CONTACT, PSF_EV_DISTAL_CONTACT)) {
                        g->touched[i] = true;
                    }
                    all = all && (g->touched[i] || g->lost[i]);
                }
            }
            if (all) {
                enter_phase(g, PSF_PHASE_LOAD, tick);
                hand_event(out, tick, PSF_HEV_ALL_CONTACT, -1);
            } else if (elapsed(g, tick, g->cfg.close_timeout)) {
                hand_event(out, tick, PSF_HEV_CLOSE_TIMEOUT, -1);
                begin_release(g, tick, g->pending);
                return;
            }
        }
        if (g->phase == PSF_PHASE_LOAD) {
            all = true;
            for (i = 0; i < PSF_N_FINGERS; ++i) {
                if (takes_part(g, i) && !g->lost[i] && f[i].state != PSF_HOLD && f[i].state != PSF_HALTED_SOFT) {
                    all = false;
                }
            }
            if (all) {
                enter_phase(g, PSF_PHASE_READY, tick);
                hand_event(out, tick, PSF_HEV_READY, -1);
            } else if (elapsed(g, tick, g->cfg.load_timeout)) {
                hand_event(out, tick, PSF_HEV_LOAD_TIMEOUT, -1);
                begin_release(g, tick, g->pending);
            }
        } else if (g->phase == PSF_PHASE_HOLDING) {
            for (i = 0; i < PSF_N_FINGERS; ++i) {
                if (takes_part(g, i) && !g->lost[i] && has_event(&f[i], PSF_EV_SUPPORT_LOST, PSF_EV_SUPPORT_LOST)) {
                    g->support_lost[i] = true;
                }
                marked += (takes_part(g, i) && g->support_lost[i]) ? 1 : 0;
            }
            need = g->cfg.drop_count < remaining ? g->cfg.drop_count : remaining;
            need = need > 1 ? need : 1;
            if (marked >= need) {
                hand_event(out, tick, PSF_HEV_DROPPED, -1);
                begin_release(g, tick, g->pending);
            }
        }
    } else if (g->phase == PSF_PHASE_RELEASE) {
        all = abs_diff(in->cmc_counts, g->cfg.cmc_open_target) <= (int64_t)g->cfg.cmc_tolerance;
        for (i = 0; i < PSF_N_FINGERS; ++i) {
            all = all && (f[i].state == PSF_IDLE || f[i].state == PSF_FAULT);
        }
        if (all) {
            enter_phase(g, PSF_PHASE_IDLE, tick);
            hand_event(out, tick, PSF_HEV_RELEASED, -1);
        } else if (elapsed(g, tick, g->cfg.release_timeout)) {
            hand_event(out, tick, PSF_HEV_RELEASE_TIMEOUT, -1);
            set_all(g->pending, PSF_CMD_STOP);
            enter_phase(g, PSF_PHASE_IDLE, tick);
        }
    }
}

void psf_hand_grasp_step(psf_hand_t *h, const psf_grasp_in_t *in, psf_grasp_out_t *out)
{
    psf_grasp_t *g = &h->grasp;
    psf_hand_in_t hin;
    int32_t i;
    out->n_events = 0u;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        out->command[i] = g->pending[i];
        g->pending[i] = PSF_CMD_NONE;
    }
    host_command(g, in, out->command, out);
    if (g->phase == PSF_PHASE_OPPOSE) {
        oppose(g, in, out->command, out);
    }
    hin.tick = in->tick;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        hin.code[i] = in->code[i];
        hin.counts[i] = in->counts[i];
        hin.command[i] = out->command[i];
    }
    hin.cmc_counts = in->cmc_counts;
    if (g->phase == PSF_PHASE_IDLE || g->phase == PSF_PHASE_RELEASE || g->phase == PSF_PHASE_FAULT) {
        hin.cmc_target = g->cfg.cmc_open_target;
    } else {
        hin.cmc_target = grasp_type_cfg(g)->cmc_target;
    }
    hin.cmc_enable = g->phase != PSF_PHASE_IDLE && g->phase != PSF_PHASE_FAULT;
    psf_hand_step(h, &hin, &out->hand);
    after_fingers(g, in, out);
    out->phase = g->phase;
    out->type = g->type;
    out->lift = g->phase == PSF_PHASE_READY || g->phase == PSF_PHASE_HOLDING;
    out->cmc_target = hin.cmc_target;
    out->cmc_enable = hin.cmc_enable;
}
