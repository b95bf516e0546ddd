"""cffi (API mode) build of ``firmware_port._psf``: the C core as a host extension for the parity tests
and the software-in-the-loop harness. setup.py compiles the core itself into the static library
``psfcore`` with the strict firmware flags (-Werror, -Wconversion, -ffp-contract=off, ...); this module
only compiles cffi's glue, which those warnings would reject, and links the library.
"""

import hashlib
from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent


def source_hash() -> str:
    """sha256 over the core's headers and sources: compiled into the extension, so that a build older
    than the sources is detectable (an editable install does not rebuild C on its own)."""
    h = hashlib.sha256()
    for p in sorted((HERE / "include").glob("*.h")) + sorted((HERE / "src").glob("*.c")):
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


CDEF = r"""
typedef enum { PSF_IDLE = 0, PSF_FREE_FLEXION = 1, PSF_CONTACT_CHECK = 2, PSF_DISTAL_SEARCH = 3, PSF_LOADING = 4,
    PSF_HOLD = 5, PSF_HALTED_SOFT = 6, PSF_HALTED_UNSTABLE = 7, PSF_PAUSED = 8, PSF_FAULT = 9, PSF_PRELOAD = 10,
    PSF_RELEASE = 11 } psf_state_t;
typedef enum { PSF_EV_NONE = 0, ... } psf_event_t;
typedef enum { PSF_CMD_NONE = 0, PSF_CMD_START = 1, PSF_CMD_PRELOAD = 2, PSF_CMD_OPEN = 3,
    PSF_CMD_STOP = 4 } psf_command_t;
#define PSF_RING ...
#define PSF_RING_R ...
#define PSF_MAX_EVENTS ...
#define PSF_PIP_ORDER ...
#define PSF_N_FINGERS ...
#define PSF_ADC_MAX_CODE ...
#define PSF_DIST_PERSIST_MAX ...
typedef enum { PSF_CFG_OK, PSF_CFG_MISSING, PSF_CFG_TABLE_SIZE, PSF_CFG_TABLE_GRID, PSF_CFG_TABLE_VALUES,
    PSF_CFG_TABLE_ORDER, PSF_CFG_TABLE_CONSTANTS, PSF_CFG_WINDOW, PSF_CFG_SLOPE_WINDOW, PSF_CFG_DELAY,
    PSF_CFG_PERSIST, PSF_CFG_THRESHOLD, PSF_CFG_SLOPE_ORDER, PSF_CFG_SUPPORT_FRACTION, PSF_CFG_DUTY,
    PSF_CFG_ADC_LIMITS, PSF_CFG_ENCODER_LIMIT, PSF_CFG_CALIBRATION, PSF_CFG_METRES_PER_COUNT, PSF_CFG_CMC,
    PSF_CFG_GRASP_CHANNELS, PSF_CFG_GRASP_MIN_CHANNELS, PSF_CFG_GRASP_TOLERANCE, PSF_CFG_GRASP_DWELL,
    PSF_CFG_GRASP_TIMEOUT, PSF_CFG_GRASP_DROP, PSF_CFG_SUPERVISION, ... } psf_cfg_t;
typedef struct { float x0; float dx; int32_t n; const float *v; } psf_utable_t;
typedef struct { psf_utable_t t_free; psf_utable_t q1_free; psf_utable_t q2_free; psf_utable_t t_locked;
    psf_utable_t x_locked; float pip_inverse[6]; float pip_inverse_l_max; float k_t; float initial_angle; }
    psf_tables_t;
typedef struct { int32_t window; int32_t type_delay; float r_prox; float r_dist; float s_load; float s_rigid;
    float s_instab; int32_t slope_window; float slope_min_dx; float rigid_eval_tension; float target_tension;
    bool halt_on_soft; float blank_excursion; float duty_close; float duty_preload; float duty_open;
    int32_t hold_settle; float dist_extension; float dist_flexion; float support_lost_fraction;
    int32_t dist_persist; int32_t adc_min_valid; int32_t adc_max_valid; int32_t max_counts_per_tick;
    int32_t adc_fail_code; float stall_duty; int32_t stall_ticks; float slack_tension; float slack_excursion;
    int32_t stuck_counts; int32_t timeout_flexion; int32_t timeout_loading; int32_t timeout_preload;
    int32_t timeout_release; }
    psf_thresholds_t;
typedef struct { float x_pc; float t_pc; float x_dc; float t_dc; float q1; float q2; float k_rel;
    float max_local_slope; int32_t grasp; int32_t rigid; float hold_baseline; float rmse; float local_slope;
    float global_slope; } psf_est_t;
typedef struct { uint32_t tick; psf_event_t event; } psf_evrec_t;
typedef struct { float duty; psf_state_t state; uint32_t n_events; psf_evrec_t events[...]; ...; } psf_tick_out_t;
typedef struct { psf_state_t state; psf_est_t est; int32_t n; int32_t head; ...; } psf_finger_t;
typedef struct { const psf_tables_t *tab[5]; const psf_thresholds_t *th; float cal_slope[5];
    float cal_intercept[5]; float metres_per_count; float cmc_gain; float cmc_max_duty; } psf_hand_config_t;
typedef struct { uint32_t tick; int32_t code[5]; int32_t counts[5]; psf_command_t command[5]; int32_t cmc_counts;
    int32_t cmc_target; bool cmc_enable; } psf_hand_in_t;
typedef struct { psf_tick_out_t finger[5]; bool pause[5]; psf_est_t est[5]; float cmc_duty; } psf_hand_out_t;
typedef enum { PSF_PHASE_IDLE = 0, PSF_PHASE_OPPOSE = 1, PSF_PHASE_CLOSE = 2, PSF_PHASE_LOAD = 3,
    PSF_PHASE_READY = 4, PSF_PHASE_HOLDING = 5, PSF_PHASE_RELEASE = 6, PSF_PHASE_FAULT = 7 } psf_phase_t;
typedef enum { PSF_GRASP_NONE = 0, PSF_GRASP_POWER = 1, PSF_GRASP_TRIPOD = 2 } psf_grasp_type_t;
typedef enum { PSF_HCMD_NONE = 0, PSF_HCMD_GRASP_POWER = 1, PSF_HCMD_GRASP_TRIPOD = 2, PSF_HCMD_LIFTED = 3,
    PSF_HCMD_RELEASE = 4, PSF_HCMD_STOP = 5 } psf_hand_command_t;
typedef enum { PSF_HEV_NONE = 0, ... } psf_hand_event_t;
#define PSF_MAX_HAND_EVENTS ...
#define PSF_THUMB_IP ...
typedef struct { int32_t cmc_target; uint32_t channels; int32_t min_channels; } psf_grasp_type_config_t;
typedef struct { psf_grasp_type_config_t type[2]; int32_t cmc_open_target; int32_t cmc_tolerance; int32_t cmc_dwell;
    int32_t oppose_timeout; int32_t close_timeout; int32_t load_timeout; int32_t release_timeout;
    int32_t drop_count; bool stop_on_fault; } psf_grasp_config_t;
typedef struct { psf_grasp_config_t cfg; psf_phase_t phase; psf_grasp_type_t type; uint32_t phase_tick; int32_t dwell;
    bool lost[5]; bool touched[5]; bool support_lost[5]; psf_command_t pending[5]; } psf_grasp_t;
typedef struct { uint32_t tick; int32_t code[5]; int32_t counts[5]; int32_t cmc_counts; psf_hand_command_t command; }
    psf_grasp_in_t;
typedef struct { uint32_t tick; psf_hand_event_t event; int32_t arg; } psf_hand_evrec_t;
typedef struct { psf_hand_out_t hand; psf_command_t command[5]; psf_phase_t phase; psf_grasp_type_t type; bool lift;
    int32_t cmc_target; bool cmc_enable; uint32_t n_events; psf_hand_evrec_t events[...]; } psf_grasp_out_t;
typedef struct { psf_finger_t finger[5]; bool active[5]; bool contacted[5]; int32_t first; bool released;
    psf_grasp_t grasp; ...; } psf_hand_t;

void psf_thresholds_default(psf_thresholds_t *th);
int psf_finger_init(psf_finger_t *f, const psf_tables_t *tab, const psf_thresholds_t *th, float cal_slope,
                    float cal_intercept, float metres_per_count);
void psf_finger_reset(psf_finger_t *f);
int psf_tables_check(const psf_tables_t *tab);
int psf_thresholds_check(const psf_thresholds_t *th);
int psf_finger_check(const psf_tables_t *tab, const psf_thresholds_t *th, float cal_slope, float cal_intercept,
                     float metres_per_count);
int psf_grasp_config_check(const psf_grasp_config_t *g);
void psf_finger_set_preload(psf_finger_t *f, float tension);
void psf_finger_step(psf_finger_t *f, int32_t code, int32_t counts, uint32_t tick, psf_command_t command,
                     bool pause, psf_tick_out_t *out);
float psf_utable_lookup(const psf_utable_t *tab, float x);
float psf_pip_inverse(const psf_tables_t *tab, float length);
int psf_hand_init(psf_hand_t *h, const psf_hand_config_t *cfg);
void psf_hand_step(psf_hand_t *h, const psf_hand_in_t *in, psf_hand_out_t *out);
bool psf_hand_pause_for(const psf_hand_t *h, int32_t i);
int psf_hand_set_thresholds(psf_hand_t *h, int32_t channel, const psf_thresholds_t *th);
void psf_grasp_config_default(psf_grasp_config_t *g);
int psf_hand_set_grasp_config(psf_hand_t *h, const psf_grasp_config_t *g);
void psf_hand_grasp_step(psf_hand_t *h, const psf_grasp_in_t *in, psf_grasp_out_t *out);
const psf_tables_t *psf_tables_default(void);
const psf_tables_t *psf_tables_channel(int32_t channel);
const char *psf_source_hash(void);
"""

ffibuilder = FFI()
ffibuilder.cdef(CDEF)
ffibuilder.set_source("firmware_port._psf",
                      '#include "psf_fw.h"\nstatic const char *psf_source_hash(void) { return "%s"; }\n'
                      % source_hash(), include_dirs=[str(HERE / "include")],
                      libraries=["psfcore"])

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
