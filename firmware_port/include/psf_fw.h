/* PSF finger state machine, estimator and hand coordinator: C99 port of policies/state_machine.py
 * (FingerStateMachine) and policies/coordinator.py (HandCoordinator), tick for tick.
 *
 * Freestanding: no heap, no stdio, no libm, no mutable globals. float32 only; every operation is written
 * in the golden model's order so that, compiled with -ffp-contract=off (no FMA contraction) and without
 * fast-math, each result is the same IEEE single-precision rounding numpy float32 produces.
 * Numbering of states, events and commands is the Python IntEnums'.
 */
#ifndef PSF_FW_H
#define PSF_FW_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PSF_RING 128      /* T/x ring length [samples], as the golden model's RING */
#define PSF_RING_R 64     /* residual ring: only the RMSE window (<= 64 samples) is ever read back */
#define PSF_MAX_EVENTS 8  /* events one finger can report in one tick (at most 4 are reachable) */
#define PSF_PIP_ORDER 5
#define PSF_N_FINGERS 5   /* PSF channels: index, middle, ring, little, thumb IP */

typedef enum {
    PSF_IDLE = 0,
    PSF_FREE_FLEXION = 1,
    PSF_CONTACT_CHECK = 2,
    PSF_DISTAL_SEARCH = 3,
    PSF_LOADING = 4,
    PSF_HOLD = 5,
    PSF_HALTED_SOFT = 6,
    PSF_HALTED_UNSTABLE = 7,
    PSF_PAUSED = 8,
    PSF_FAULT = 9,
    PSF_PRELOAD = 10,
    PSF_RELEASE = 11
} psf_state_t;

typedef enum {
    PSF_EV_NONE = 0,
    PSF_EV_STARTED = 1,
    PSF_EV_CONTACT_CROSSING = 2,
    PSF_EV_PROXIMAL_CONTACT = 3,
    PSF_EV_DISTAL_CONTACT = 4,
    PSF_EV_RIGID = 5,
    PSF_EV_SOFT = 6,
    PSF_EV_UNSTABLE = 7,
    PSF_EV_TARGET_REACHED = 8,
    PSF_EV_PRELOADED = 9,
    PSF_EV_FORCED_EXTENSION = 10,
    PSF_EV_FORCED_FLEXION = 11,
    PSF_EV_SUPPORT_LOST = 12,
    PSF_EV_PAUSED = 13,
    PSF_EV_RESUMED = 14,
    PSF_EV_FAULT_ADC_RANGE = 15,
    PSF_EV_FAULT_ENCODER_JUMP = 16,
    PSF_EV_FAULT_TICK_GAP = 17,
    PSF_EV_RELEASED = 18,
    /* issue 12: supervision of the motor-driving phases (policies/state_machine.py Thresholds) */
    PSF_EV_FAULT_MOTOR_STALL = 19,
    PSF_EV_FAULT_TENDON_SLACK = 20,
    PSF_EV_FAULT_ADC_STUCK = 21,
    PSF_EV_FAULT_SENSOR_DROPOUT = 22,
    PSF_EV_FAULT_TIMEOUT = 23
} psf_event_t;

typedef enum {
    PSF_CMD_NONE = 0,
    PSF_CMD_START = 1,
    PSF_CMD_PRELOAD = 2,
    PSF_CMD_OPEN = 3,
    PSF_CMD_STOP = 4
} psf_command_t;

/* UniformTable: values on x0 + i*dx, i = 0..n-1, linear interpolation, clamped at the ends. */
typedef struct {
    float x0;
    float dx;
    int32_t n;
    const float *v;
} psf_utable_t;

/* FingerTables (generated into psf_tables.h by firmware_port/gen_tables.py). */
typedef struct {
    psf_utable_t t_free;
    psf_utable_t q1_free;
    psf_utable_t q2_free;
    psf_utable_t t_locked;
    psf_utable_t x_locked;
    float pip_inverse[PSF_PIP_ORDER + 1]; /* lowest order first, theta = sum c_k (l / 1 mm)^k */
    float pip_inverse_l_max;
    float k_t;
    float initial_angle;
} psf_tables_t;

/* Thresholds: same fields, same defaults (psf_thresholds_default) as the Python dataclass. */
typedef struct {
    int32_t window;
    int32_t type_delay;
    float r_prox;
    float r_dist;
    float s_load;
    float s_rigid;
    float s_instab;
    int32_t slope_window;
    float slope_min_dx;
    float rigid_eval_tension;
    float target_tension;
    bool halt_on_soft;
    float blank_excursion;
    float duty_close;
    float duty_preload;
    float duty_open;
    int32_t hold_settle;
    float dist_extension;
    float dist_flexion;
    float support_lost_fraction;
    int32_t dist_persist;
    int32_t adc_min_valid;
    int32_t adc_max_valid;
    int32_t max_counts_per_tick;
    /* supervision of the motor-driving phases (the Python Thresholds' comments derive each) */
    int32_t adc_fail_code;   /* the HAL's failed ADC read (psf_hal.h PSF_HAL_ADC_FAIL) */
    float stall_duty;        /* |duty| at or above which the spool must turn */
    int32_t stall_ticks;     /* driven ticks without a count: FAULT_MOTOR_STALL */
    float slack_tension;     /* N: the tendon is taut at or above this reading */
    float slack_excursion;   /* m of excursion without slack_tension: FAULT_TENDON_SLACK */
    int32_t stuck_counts;    /* counts moved on one identical code: FAULT_ADC_STUCK */
    int32_t timeout_flexion; /* driven ticks of FREE_FLEXION, DISTAL_SEARCH: FAULT_TIMEOUT */
    int32_t timeout_loading;
    int32_t timeout_preload;
    int32_t timeout_release;
} psf_thresholds_t;

/* The Python defaults, in field order (a constant initializer, so a board can keep them in flash). */
#define PSF_THRESHOLDS_DEFAULTS                                                                              \
    {50, 75, 0.4f, 1.0f, 2000.0f, 4150.0f, 800.0f, 80, 40.0e-6f, 20.0f, 40.0f, true, 4.0e-3f, 1.0f, 0.3f,    \
     -1.0f, 50, 0.6f, 0.6f, 0.25f, 10, 1, 2046, 40, -1, 0.1f, 40, 0.3f, 0.7e-3f, 210, 3000, 8500, 2000, 2000}

/* ---- configuration checks: what psf_finger_init, psf_hand_init, psf_hand_set_thresholds and
 * psf_hand_set_grasp_config return. 0 accepts the config; each refused rule has its own code, so that a
 * board can report which one failed (policies/state_machine.py check_* raise ValueError naming the field
 * on the same rules). A refused config leaves the finger/hand as it was; the board main drives no motor. */
#define PSF_ADC_MAX_CODE 2047          /* ADS1015 single-ended: codes 0..2047 (hand_urdf SensorParams) */
#define PSF_DIST_PERSIST_MAX 0x3FFFFFFF /* the C disturbance counter saturates at 2^30 */
#define PSF_STALL_TICKS_MAX 255         /* the stall counter is a byte */
#define PSF_STUCK_COUNTS_MAX 32766      /* the stuck-code sum is an int16 saturating at 32767 */
typedef enum {
    PSF_CFG_OK = 0,
    PSF_CFG_MISSING = -1,          /* tables or thresholds NULL (e.g. a channel outside 0..4) */
    PSF_CFG_TABLE_SIZE = -2,       /* a table with n < 1 or no values */
    PSF_CFG_TABLE_GRID = -3,       /* a table's x0 not finite or dx not finite and > 0 */
    PSF_CFG_TABLE_VALUES = -4,     /* a table entry not finite */
    PSF_CFG_TABLE_ORDER = -5,      /* a table decreasing somewhere (tension, excursion, angles rise) */
    PSF_CFG_TABLE_CONSTANTS = -6,  /* PIP inverse coefficient, initial angle not finite; l_max not finite
                                    * and >= 0; k_t not finite and > 0 */
    PSF_CFG_WINDOW = -7,           /* window outside [2, PSF_RING_R] */
    PSF_CFG_SLOPE_WINDOW = -8,     /* slope_window outside [1, PSF_RING - 1] */
    PSF_CFG_DELAY = -9,            /* type_delay or hold_settle < 0 */
    PSF_CFG_PERSIST = -10,         /* dist_persist outside [1, PSF_DIST_PERSIST_MAX] */
    PSF_CFG_THRESHOLD = -11,       /* r_prox, r_dist, s_load, s_rigid, s_instab, slope_min_dx,
                                    * rigid_eval_tension, target_tension, dist_extension, dist_flexion not
                                    * finite and > 0, or blank_excursion not finite and >= 0 */
    PSF_CFG_SLOPE_ORDER = -12,     /* s_instab >= s_rigid: a loading slope would be both */
    PSF_CFG_SUPPORT_FRACTION = -13, /* support_lost_fraction outside (0, 1) */
    PSF_CFG_DUTY = -14,            /* not 0 < duty_preload <= duty_close <= 1 and -1 <= duty_open < 0 */
    PSF_CFG_ADC_LIMITS = -15,      /* adc_min_valid/adc_max_valid outside [0, PSF_ADC_MAX_CODE] or min >= max */
    PSF_CFG_ENCODER_LIMIT = -16,   /* max_counts_per_tick < 1 */
    PSF_CFG_CALIBRATION = -17,     /* cal_slope not finite and > 0, cal_intercept not finite */
    PSF_CFG_METRES_PER_COUNT = -18, /* metres_per_count not finite and > 0 */
    PSF_CFG_CMC = -19,             /* cmc_gain not finite and > 0, or cmc_max_duty outside (0, 1] */
    PSF_CFG_GRASP_CHANNELS = -20,  /* a grasp type's channel mask empty, beyond bit 4, or without the thumb IP */
    PSF_CFG_GRASP_MIN_CHANNELS = -21, /* min_channels outside [1, channels in the mask] */
    PSF_CFG_GRASP_TOLERANCE = -22, /* cmc_tolerance < 0 */
    PSF_CFG_GRASP_DWELL = -23,     /* cmc_dwell < 1 */
    PSF_CFG_GRASP_TIMEOUT = -24,   /* oppose/close/load/release timeout < 1 */
    PSF_CFG_GRASP_DROP = -25,      /* drop_count < 1 */
    PSF_CFG_SUPERVISION = -26      /* the driving phases' rules: adc_fail_code inside [adc_min_valid,
                                    * adc_max_valid]; stall_duty not in (0, 1]; slack_tension, slack_excursion
                                    * not finite and > 0; stall_ticks outside [1, PSF_STALL_TICKS_MAX],
                                    * stuck_counts outside [1, PSF_STUCK_COUNTS_MAX], a timeout outside
                                    * [1, PSF_DIST_PERSIST_MAX] */
} psf_cfg_t;

/* Estimates (NaN until known), the Python Estimates' fields. */
typedef struct {
    float x_pc;
    float t_pc;
    float x_dc;
    float t_dc;
    float q1;
    float q2;
    float k_rel;
    float max_local_slope;
    int32_t grasp; /* 0 unknown, 1 adaptive, 2 distal-only */
    int32_t rigid; /* -1 unknown, 1 rigid, 0 soft */
    float hold_baseline;
    float rmse;
    float local_slope;
    float global_slope;
} psf_est_t;

/* Ticks are uint32_t and wrap (UINT32_MAX -> 0 is the next tick, ~49.7 days at 1 kHz): every duration is
 * a modular difference (uint32_t)(tick - since), so a wrap is not a fault and no arithmetic overflows. */
typedef struct {
    uint32_t tick;
    psf_event_t event;
} psf_evrec_t;

typedef struct {
    float duty;
    psf_state_t state;
    uint32_t n_events;
    psf_evrec_t events[PSF_MAX_EVENTS];
} psf_tick_out_t;

typedef struct {
    const psf_tables_t *tab;
    const psf_thresholds_t *th;
    float cal_a;
    float cal_b;
    float mpc;
    float r_prox2;
    float r_dist2;
    float inv_window;
    psf_state_t state;
    psf_state_t resume_state;
    psf_est_t est;
    int32_t n;
    int32_t head;
    uint32_t last_tick;
    int32_t last_counts;
    uint32_t phase_tick;
    uint32_t crossing_tick;
    uint32_t contact_tick;
    float x_lock0;
    float preload_target;
    int32_t dist_count;
    int32_t dist_sign;
    bool rigid_seen;
    bool have_last; /* a previous sample exists: last_tick/last_counts are the continuity reference
                     * (next to rigid_seen: the padding already there holds it, no RAM added) */
    /* supervision of the driving phases (FingerStateMachine._supervise), packed for the 8 KB RAM budget: the
     * two bytes sit in the padding after the bools; a driving phase's tick count is n (ring pushes in
     * FREE_FLEXION, DISTAL_SEARCH, LOADING; counted by supervise in PRELOAD and RELEASE) */
    uint8_t drove; /* the previous tick's duty: bit 0 |duty| >= stall_duty, bit 1 duty >= stall_duty */
    uint8_t still; /* consecutive driven ticks without a count (stall_ticks <= PSF_STALL_TICKS_MAX) */
    float t;
    float x;
    int16_t last_code;  /* the previous sample's code, clamped to int16 (an out-of-range code faults) */
    int16_t same_moved; /* counts moved on one identical code (flexing, taut); saturates at 32767 */
    float x_taut;       /* excursion at the last sample with tension >= slack_tension */
    float buf_t[PSF_RING];
    float buf_x[PSF_RING];
    float buf_r[PSF_RING_R];
} psf_finger_t;

/* ---- finger ---- */
void psf_thresholds_default(psf_thresholds_t *th);
/* The rules of psf_cfg_t for one part of the config: PSF_CFG_OK or the first rule refused. */
int psf_tables_check(const psf_tables_t *tab);
int psf_thresholds_check(const psf_thresholds_t *th);
/* Everything psf_finger_init checks (tables, thresholds, calibration, in that order), without a finger. */
int psf_finger_check(const psf_tables_t *tab, const psf_thresholds_t *th, float cal_slope, float cal_intercept,
                     float metres_per_count);
/* PSF_CFG_OK, or the psf_cfg_t code of the first refused rule (tables, thresholds, calibration, in that
 * order); the finger is then left as it was. tab and th must outlive the finger (they are not copied). */
int psf_finger_init(psf_finger_t *f, const psf_tables_t *tab, const psf_thresholds_t *th, float cal_slope,
                    float cal_intercept, float metres_per_count);
void psf_finger_reset(psf_finger_t *f);
void psf_finger_set_preload(psf_finger_t *f, float tension);
/* One 1 ms tick. tick: any uint32_t; the next call must pass tick + 1 (mod 2^32), else FAULT_TICK_GAP. */
void psf_finger_step(psf_finger_t *f, int32_t code, int32_t counts, uint32_t tick, psf_command_t command,
                     bool pause, psf_tick_out_t *out);
float psf_utable_lookup(const psf_utable_t *tab, float x);
float psf_pip_inverse(const psf_tables_t *tab, float length);

/* ---- hand: five PSF channels + thumb CMC rotation, with the contact-pause coordinator ---- */
typedef struct {
    const psf_tables_t *tab[PSF_N_FINGERS];
    const psf_thresholds_t *th;
    float cal_slope[PSF_N_FINGERS];
    float cal_intercept[PSF_N_FINGERS];
    float metres_per_count;
    float cmc_gain;     /* duty per encoder count of position error */
    float cmc_max_duty; /* saturation of the CMC duty */
} psf_hand_config_t;

typedef struct {
    uint32_t tick;
    int32_t code[PSF_N_FINGERS];
    int32_t counts[PSF_N_FINGERS];
    psf_command_t command[PSF_N_FINGERS];
    int32_t cmc_counts;
    int32_t cmc_target; /* CMC rotation position command [counts] */
    bool cmc_enable;
} psf_hand_in_t;

typedef struct {
    psf_tick_out_t finger[PSF_N_FINGERS];
    bool pause[PSF_N_FINGERS]; /* the pause input each finger got this tick */
    psf_est_t est[PSF_N_FINGERS];
    float cmc_duty;
} psf_hand_out_t;

/* Grasp layer types: numbering of the Python IntEnums Phase, GraspType, HandCommand, HandEvent. */
#define PSF_MAX_HAND_EVENTS 16 /* hand events in one tick (at most 9 are reachable) */
#define PSF_THUMB_IP 4         /* channel of the thumb IP: the opposing digit of both grasp types */

typedef enum {
    PSF_PHASE_IDLE = 0,
    PSF_PHASE_OPPOSE = 1,
    PSF_PHASE_CLOSE = 2,
    PSF_PHASE_LOAD = 3,
    PSF_PHASE_READY = 4,
    PSF_PHASE_HOLDING = 5,
    PSF_PHASE_RELEASE = 6,
    PSF_PHASE_FAULT = 7 /* a finger faulted with stop_on_fault: all motors off until the host's STOP */
} psf_phase_t;
#define PSF_N_PHASES 8 /* IDLE .. FAULT (the fuzz harness's phase range) */
#define PSF_N_PHASES 8 /* phases 0..PSF_N_PHASES-1 (the fuzz harness's range check) */

typedef enum { PSF_GRASP_NONE = 0, PSF_GRASP_POWER = 1, PSF_GRASP_TRIPOD = 2 } psf_grasp_type_t;

typedef enum {
    PSF_HCMD_NONE = 0,
    PSF_HCMD_GRASP_POWER = 1,
    PSF_HCMD_GRASP_TRIPOD = 2,
    PSF_HCMD_LIFTED = 3,
    PSF_HCMD_RELEASE = 4,
    PSF_HCMD_STOP = 5
} psf_hand_command_t;

typedef enum {
    PSF_HEV_NONE = 0,
    PSF_HEV_GRASP_STARTED = 1, /* arg: the grasp type */
    PSF_HEV_OPPOSED = 2,
    PSF_HEV_ALL_CONTACT = 3,
    PSF_HEV_READY = 4,
    PSF_HEV_LIFT_CONFIRMED = 5,
    PSF_HEV_DROPPED = 6,
    PSF_HEV_RELEASED = 7,
    PSF_HEV_STOPPED = 8,
    PSF_HEV_CHANNEL_LOST = 9, /* arg: the channel */
    PSF_HEV_ABORTED = 10,
    PSF_HEV_OPPOSE_TIMEOUT = 11,
    PSF_HEV_CLOSE_TIMEOUT = 12,
    PSF_HEV_LOAD_TIMEOUT = 13,
    PSF_HEV_RELEASE_TIMEOUT = 14,
    PSF_HEV_REJECTED = 15, /* arg: the rejected command */
    PSF_HEV_FAULT_STOP = 16 /* stop_on_fault: a finger in FAULT stopped the grasp; arg: that channel */
} psf_hand_event_t;

typedef struct {
    int32_t cmc_target;   /* thumb CMC opposition target [encoder counts] */
    uint32_t channels;    /* bit i: channel i takes part (must include PSF_THUMB_IP) */
    int32_t min_channels; /* fewest channels the grasp goes on with before the lift */
} psf_grasp_type_config_t;

typedef struct {
    psf_grasp_type_config_t type[2]; /* [0] power, [1] tripod */
    int32_t cmc_open_target;         /* counts */
    int32_t cmc_tolerance;           /* counts */
    int32_t cmc_dwell;               /* ticks */
    int32_t oppose_timeout;          /* ticks */
    int32_t close_timeout;
    int32_t load_timeout;
    int32_t release_timeout;
    int32_t drop_count; /* channels whose SUPPORT_LOST means the object dropped */
    bool stop_on_fault; /* issue 12: a finger in FAULT stops the grasp (PSF_PHASE_FAULT); false: issue 9's rule */
} psf_grasp_config_t;

/* GraspConfig's defaults (policies/coordinator.py): power 95 deg, tripod 60 deg at 20.1 counts/deg. */
#define PSF_GRASP_CONFIG_DEFAULTS                                                                            \
    {{{1910, 0x1Fu, 3}, {1206, 0x13u, 2}}, 0, 20, 20, 3000, 3000, 5000, 3000, 2, false}

typedef struct {
    psf_grasp_config_t cfg;
    psf_phase_t phase;
    psf_grasp_type_t type;
    uint32_t phase_tick;
    int32_t dwell;
    bool lost[PSF_N_FINGERS];
    bool touched[PSF_N_FINGERS];
    bool support_lost[PSF_N_FINGERS];
    psf_command_t pending[PSF_N_FINGERS]; /* commands a transition left for the next tick */
} psf_grasp_t;

typedef struct {
    uint32_t tick;
    int32_t code[PSF_N_FINGERS];
    int32_t counts[PSF_N_FINGERS];
    int32_t cmc_counts;
    psf_hand_command_t command;
} psf_grasp_in_t;

typedef struct {
    uint32_t tick;
    psf_hand_event_t event;
    int32_t arg; /* -1 unless the event says */
} psf_hand_evrec_t;

typedef struct {
    psf_hand_out_t hand;                   /* the per-finger layer's output */
    psf_command_t command[PSF_N_FINGERS]; /* the per-finger commands issued this tick */
    psf_phase_t phase;                     /* after the tick */
    psf_grasp_type_t type;
    bool lift; /* READY or HOLDING: the host lifts, then sends LIFTED */
    int32_t cmc_target;
    bool cmc_enable;
    uint32_t n_events;
    psf_hand_evrec_t events[PSF_MAX_HAND_EVENTS];
} psf_grasp_out_t;

typedef struct {
    psf_finger_t finger[PSF_N_FINGERS];
    bool active[PSF_N_FINGERS];
    bool contacted[PSF_N_FINGERS];
    int32_t first; /* channel of the first contact of the running grasp, -1 none */
    bool released; /* every active finger has reported its contact: the first one resumed */
    float cmc_gain;
    float cmc_max_duty;
    psf_grasp_t grasp; /* the grasp layer (psf_hand_grasp_step); IDLE after psf_hand_init */
} psf_hand_t;

/* PSF_CFG_OK, or the psf_cfg_t code of the first refused rule (the channels' tables, thresholds and
 * calibrations in channel order, then the CMC loop's gain and saturation). */
int psf_hand_init(psf_hand_t *h, const psf_hand_config_t *cfg);
void psf_hand_step(psf_hand_t *h, const psf_hand_in_t *in, psf_hand_out_t *out);
/* The pause input the coordinator gives channel i on the next tick. */
bool psf_hand_pause_for(const psf_hand_t *h, int32_t i);
/* Per-channel thresholds (after psf_hand_init, before the first step): channel's finger re-initialised on
 * th with its tables and calibration; 0, or PSF_CFG_MISSING for a channel outside 0..4, or the code of the
 * refused threshold rule (the finger is then unchanged). th must outlive the hand. */
int psf_hand_set_thresholds(psf_hand_t *h, int32_t channel, const psf_thresholds_t *th);

/* ---- grasp layer: policies/coordinator.py HandCoordinator.grasp_step (rules in its module docstring) ----
 * psf_hand_init installs psf_grasp_config_default; psf_hand_set_grasp_config replaces it (0, or the
 * psf_cfg_t code of the refused rule: it is then left as it was) and puts the layer back to IDLE. */
int psf_grasp_config_check(const psf_grasp_config_t *g);
/* One tick: */
void psf_grasp_config_default(psf_grasp_config_t *g);
int psf_hand_set_grasp_config(psf_hand_t *h, const psf_grasp_config_t *g);
void psf_hand_grasp_step(psf_hand_t *h, const psf_grasp_in_t *in, psf_grasp_out_t *out);

/* ---- generated tables (psf_tables.c) ---- */
/* The middle finger's set: the one-finger default. */
const psf_tables_t *psf_tables_default(void);
/* Channel ch's own set (0 index, 1 middle, 2 ring, 3 little, 4 thumb IP); NULL outside 0..PSF_N_FINGERS-1. */
const psf_tables_t *psf_tables_channel(int32_t channel);

#ifdef __cplusplus
}
#endif
#endif
