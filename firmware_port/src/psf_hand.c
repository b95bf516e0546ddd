/* Hand level: five PSF channels (index, middle, ring, little, thumb IP), the thumb CMC rotation and the
 * contact-pause coordinator; a port of policies/coordinator.py (HandCoordinator), same order of steps. */
#include "psf_fw.h"

int psf_hand_init(psf_hand_t *h, const psf_hand_config_t *cfg)
{
    int32_t i;
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        if (psf_finger_init(&h->finger[i], cfg->tab[i], cfg->th, cfg->cal_slope[i], cfg->cal_intercept[i],
                            cfg->metres_per_count) != 0) {
            return -1;
        }
        h->active[i] = false;
        h->contacted[i] = false;
    }
    h->first = -1;
    h->released = false;
    h->cmc_gain = cfg->cmc_gain;
    h->cmc_max_duty = cfg->cmc_max_duty;
    return 0;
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
        out->est[i] = h->finger[i].est;
    }
    coordinate(h, out);
    out->cmc_duty = cmc_duty(h, in);
}
