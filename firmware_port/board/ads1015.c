/* ADS1015 round scheduler over an LPI2C master (ads1015.h). Non-blocking: every call pushes what the
 * transmit FIFO takes, collects what finished and returns. */
#include "ads1015.h"

enum { DEV_CONFIG = 0, DEV_CONVERTING = 1, DEV_READ = 2, DEV_DONE = 3 };
enum { KIND_NONE = 0, KIND_CONFIG = 1, KIND_READ = 2 };

static uint32_t rd(const ads_bus_t *b, uint32_t off)
{
    return b->io.rd(b->io.ctx, off);
}

static void wr(const ads_bus_t *b, uint32_t off, uint32_t v)
{
    b->io.wr(b->io.ctx, off, v);
}

static void master_config(const ads_bus_t *b)
{
    wr(b, LPI2C_MCR, LPI2C_MCR_RST); /* resets the master logic and its registers (not MCR) */
    wr(b, LPI2C_MCR, 0u);
    wr(b, LPI2C_MCFGR0, 0u);
    wr(b, LPI2C_MCFGR1, b->timing.mcfgr1);
    wr(b, LPI2C_MCFGR2, b->timing.mcfgr2);
    wr(b, LPI2C_MCFGR3, b->timing.mcfgr3);
    wr(b, LPI2C_MCCR0, b->timing.mccr0);
    wr(b, LPI2C_MCCR1, b->timing.mccr0);
    wr(b, LPI2C_MFCR, 0u);
    wr(b, LPI2C_MIER, 0u); /* polled: no interrupt */
    wr(b, LPI2C_MSR, LPI2C_MSR_W1C);
    wr(b, LPI2C_MCR, LPI2C_MCR_MEN);
}

static void start_round(ads_bus_t *b)
{
    uint32_t i;
    uint32_t s;
    for (i = 0u; i < b->n_dev; ++i) {
        b->state[i] = b->dev[i].n_slots > 0u ? (uint8_t)DEV_CONFIG : (uint8_t)DEV_DONE;
        b->slot[i] = 0u;
        for (s = 0u; s < b->dev[i].n_slots; ++s) {
            b->code[b->dev[i].channel[s]] = ADS_FAIL;
        }
    }
}

void ads_bus_init(ads_bus_t *b, lpi2c_io_t io, const lpi2c_timing_t *timing, const ads_device_t *dev,
                  uint32_t n_dev, uint32_t conv_time, uint32_t now)
{
    uint32_t i;
    b->io = io;
    b->timing = *timing;
    b->dev = dev;
    b->n_dev = n_dev > ADS_MAX_DEVICES ? ADS_MAX_DEVICES : n_dev;
    b->conv_time = conv_time;
    b->cur = -1;
    b->kind = (uint8_t)KIND_NONE;
    b->n_words = 0u;
    b->n_pushed = 0u;
    b->recovering = false;
    b->n_nack = 0u;
    b->n_late = 0u;
    for (i = 0u; i < ADS_MAX_CHANNELS; ++i) {
        b->code[i] = ADS_FAIL;
    }
    master_config(b);
    start_round(b);
    ads_bus_step(b, now);
}

bool ads_bus_round_done(const ads_bus_t *b)
{
    uint32_t i;
    for (i = 0u; i < b->n_dev; ++i) {
        if (b->state[i] != (uint8_t)DEV_DONE) {
            return false;
        }
    }
    return b->cur < 0;
}

void ads_bus_begin_tick(ads_bus_t *b, uint32_t now, int32_t *codes)
{
    uint32_t i;
    uint32_t s;
    if (codes != 0) {
        for (i = 0u; i < b->n_dev; ++i) {
            for (s = 0u; s < b->dev[i].n_slots; ++s) {
                const uint32_t ch = b->dev[i].channel[s];
                codes[ch] = b->code[ch];
            }
        }
    }
    if (!ads_bus_round_done(b)) {
        ++b->n_late;
        if (b->cur >= 0 || b->recovering || (rd(b, LPI2C_MSR) & LPI2C_MSR_MBF) != 0u) {
            /* a transaction could not finish in a whole tick (a device holding SCL or SDA, or a master
             * wedged mid-transfer): reset the master rather than wait for it */
            master_config(b);
        }
        b->cur = -1;
        b->kind = (uint8_t)KIND_NONE;
        b->recovering = false;
    }
    start_round(b);
    ads_bus_step(b, now);
}

static void begin_transaction(ads_bus_t *b, uint32_t d, uint8_t kind)
{
    const ads_device_t *dv = &b->dev[d];
    const uint32_t a = (uint32_t)dv->addr << 1;
    if (kind == (uint8_t)KIND_CONFIG) {
        const uint32_t cfg = ADS_CONFIG_OS | ADS_CONFIG_MUX_SINGLE(dv->mux[b->slot[d]]) | ADS_CONFIG_BASE;
        b->words[0] = (uint16_t)(LPI2C_CMD_START | a);
        b->words[1] = (uint16_t)(LPI2C_CMD_TX | 0x01u);
        b->words[2] = (uint16_t)(LPI2C_CMD_TX | (cfg >> 8));
        b->words[3] = (uint16_t)(LPI2C_CMD_TX | (cfg & 0xFFu));
        b->words[4] = (uint16_t)LPI2C_CMD_STOP;
    } else {
        b->words[0] = (uint16_t)(LPI2C_CMD_START | a);
        b->words[1] = (uint16_t)(LPI2C_CMD_TX | 0x00u);
        b->words[2] = (uint16_t)(LPI2C_CMD_START | a | 1u);
        b->words[3] = (uint16_t)(LPI2C_CMD_RX | 1u); /* 2 bytes */
        b->words[4] = (uint16_t)LPI2C_CMD_STOP;
    }
    b->n_words = (uint8_t)ADS_MAX_WORDS;
    b->n_pushed = 0u;
    b->cur = (int8_t)d;
    b->kind = kind;
    wr(b, LPI2C_MSR, LPI2C_MSR_W1C);
}

/* the device's remaining slots of this round fail (their codes stay ADS_FAIL) */
static void device_failed(ads_bus_t *b, uint32_t d)
{
    b->state[d] = (uint8_t)DEV_DONE;
}

static void finish_transaction(ads_bus_t *b, uint32_t now)
{
    const uint32_t d = (uint32_t)b->cur;
    const ads_device_t *dv = &b->dev[d];
    if (b->kind == (uint8_t)KIND_CONFIG) {
        b->state[d] = (uint8_t)DEV_CONVERTING;
        b->t_conv[d] = now; /* the STOP was seen by now: the conversion started no later */
    } else {
        const uint32_t hi = rd(b, LPI2C_MRDR);
        const uint32_t lo = rd(b, LPI2C_MRDR);
        if (((hi | lo) & LPI2C_MRDR_RXEMPTY) != 0u) {
            device_failed(b, d);
        } else {
            const uint32_t raw = (((hi & 0xFFu) << 8) | (lo & 0xFFu)) >> 4; /* 12-bit two's complement */
            b->code[dv->channel[b->slot[d]]] = (raw & 0x800u) != 0u ? 0 : (int32_t)raw;
            b->slot[d] = (uint8_t)(b->slot[d] + 1u);
            b->state[d] = b->slot[d] < dv->n_slots ? (uint8_t)DEV_CONFIG : (uint8_t)DEV_DONE;
        }
    }
    b->cur = -1;
    b->kind = (uint8_t)KIND_NONE;
}

void ads_bus_step(ads_bus_t *b, uint32_t now)
{
    uint32_t i;
    uint32_t msr;
    for (;;) {
        if (b->cur >= 0) {
            msr = rd(b, LPI2C_MSR);
            if ((msr & LPI2C_MSR_ERRORS) != 0u) {
                /* NACK (device absent or busy), lost arbitration, FIFO error, pin-low timeout: empty the
                 * FIFOs, release the bus with a STOP, fail the device's slots of this round */
                wr(b, LPI2C_MCR, LPI2C_MCR_MEN | LPI2C_MCR_RTF | LPI2C_MCR_RRF);
                wr(b, LPI2C_MSR, LPI2C_MSR_W1C);
                wr(b, LPI2C_MTDR, LPI2C_CMD_STOP);
                ++b->n_nack;
                device_failed(b, (uint32_t)b->cur);
                b->cur = -1;
                b->kind = (uint8_t)KIND_NONE;
                b->recovering = true;
                continue;
            }
            while (b->n_pushed < b->n_words && LPI2C_MFSR_TXCOUNT(rd(b, LPI2C_MFSR)) < LPI2C_TX_FIFO) {
                wr(b, LPI2C_MTDR, b->words[b->n_pushed]);
                ++b->n_pushed;
            }
            if (b->n_pushed < b->n_words || (msr & LPI2C_MSR_SDF) == 0u ||
                (b->kind == (uint8_t)KIND_READ && LPI2C_MFSR_RXCOUNT(rd(b, LPI2C_MFSR)) < 2u)) {
                return; /* on the wire */
            }
            wr(b, LPI2C_MSR, LPI2C_MSR_SDF);
            finish_transaction(b, now);
            continue;
        }
        if (b->recovering) {
            if ((rd(b, LPI2C_MSR) & LPI2C_MSR_MBF) != 0u) {
                return;
            }
            wr(b, LPI2C_MSR, LPI2C_MSR_W1C);
            b->recovering = false;
        }
        /* next transaction: a finished conversion's read first (it frees its device for its next slot),
         * else a device's next Config write */
        for (i = 0u; i < b->n_dev; ++i) {
            if (b->state[i] == (uint8_t)DEV_CONVERTING && now - b->t_conv[i] >= b->conv_time) {
                b->state[i] = (uint8_t)DEV_READ;
            }
        }
        for (i = 0u; i < b->n_dev && b->state[i] != (uint8_t)DEV_READ; ++i) {
        }
        if (i < b->n_dev) {
            begin_transaction(b, i, (uint8_t)KIND_READ);
            continue;
        }
        for (i = 0u; i < b->n_dev && b->state[i] != (uint8_t)DEV_CONFIG; ++i) {
        }
        if (i < b->n_dev) {
            begin_transaction(b, i, (uint8_t)KIND_CONFIG);
            continue;
        }
        return;
    }
}
