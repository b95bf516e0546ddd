/* The tendon bank's per-tick plant math (envs/tendon_bank.py's reference, bit for bit): tendon path
 * (paper eqs. (5)-(9), hand_urdf.tendon.TendonPath), sliding block, gearmotor, encoder, potentiometer + ADC
 * code (eq. (1)), joint and pad torques, routing-friction bounds. Host-only (libm), never on the Teensy. */
#ifndef TENDON_BANK_H
#define TENDON_BANK_H

#include <stdint.h>

#define TB_MAX_SWITCH 8

typedef struct {
    /* kind and layout */
    int32_t thumb;          /* 1: the thumb IP (one tendon joint, l_ip) */
    int32_t n_tendon;       /* tendon joints: 2 (finger) or 1 (thumb IP) */
    int32_t offset;         /* the channel's first joint in the bank's joint arrays */
    int32_t tendon_offset;  /* its first tendon joint in the friction-bound array */
    /* MCP routing (tendon._McpGeometry, metres and radians) and its branch schedule */
    double ex, ey, ax, ay, bx, by, cx, cy, r, phi_bc, s_bc, phi_ea, s_ea;
    int32_t n_switch;
    double switches[TB_MAX_SWITCH];
    int32_t branches[TB_MAX_SWITCH + 1];
    double p0_mcp;
    /* PIP (or thumb IP) bushing and knot */
    double pip_bx, pip_by, pip_kx, pip_ky, pip_r, p0_pip;
    /* joints */
    double q0, band_edge, stop_band;
    double spring_zero[2], damping[2], stop_damping[2], lo_edge[2], hi_edge[2];
    double k, pad_k, pad_c, mu;
    /* motor */
    double deadband, v0, stall, blend, dt, x_lo, x_hi;
    /* sliding block */
    int32_t rigid;
    double ks, kc, y_max, t_stop, k_es, c_dt, travel;
    /* potentiometer, ADC, encoder, skew */
    double x0, scale, mpc, frac;
    int32_t max_code, skew;
    /* state */
    double excursion, speed, y, tension, prev_disp;
    int32_t block_due;
} tb_channel;

typedef struct {
    int32_t n;              /* channels */
    tb_channel *ch;
    const double *q_in;     /* joint positions as read (bank joint order) */
    const double *qd_in;    /* joint velocities */
    const double *noise;    /* n x noise_stride ADC noise [LSB] (NULL: no noise) */
    int32_t noise_stride;
    const double *duty;     /* n duties */
    double *q, *qd;         /* n x 3 */
    double *tension, *elastic, *excursion, *length, *disp;  /* n */
    double *arms, *torques; /* n x 2 */
    int64_t *codes, *counts; /* n */
    double *forces;         /* every channel joint: tendon torques then the pad force */
    double *bounds;         /* every tendon joint: routing-friction bound */
} tb_bank;

double tb_py_hypot(double x, double y);
void tb_path(const tb_channel *c, double q1, double q2, double *length, double *m1, double *m2);
void tb_reset(tb_bank *b);
void tb_sense(tb_bank *b, int32_t noise_i);
int32_t tb_actuate(tb_bank *b);

#endif
