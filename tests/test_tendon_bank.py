"""The tendon bank (issue 9, items 1 and 4): N PSF channels of one body per tick, one joint read and one
torque write for all of them.

* the Python reference bank is PsfModule's physics, bit for bit: a one-channel bank against PsfModule on
  every bench module (fingers and thumb), and the five-channel bank on hand.urdf against five PsfModules
  (each with its own calls), friction off and on, ADC noise on;
* the sampling skew: a slot-0 channel reads the block one tick late, a skewed one the linear interpolation
  of the block displacement across the tick (module docstring of ``envs.tendon_bank``);
* the compiled twin (``backend="c"``) equals the reference bit for bit over long random and scripted runs
  on every channel, friction on/off, skew on/off;
* the I/O budget: one getJointStates and one TORQUE_CONTROL write per tick (+ one VELOCITY_CONTROL with
  friction);
* inputs are validated with clear errors.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pybullet as pb
import pytest

from envs.actuator import SeaCalibration
from envs.bullet_sim import BulletSim
from envs.psf_module import PsfModule
from envs.tendon_bank import BankChannel, TendonBank
from hand_urdf import DEFAULT_HAND
from hand_urdf.channels import CHANNELS_BY_NAME, PSF_CHANNELS, THUMB_IP
from hand_urdf.params import preload as preload_by_name
from hand_urdf.urdf_builder import URDF_DIR

HAND = DEFAULT_HAND
CAL = SeaCalibration.nominal(HAND.sea, HAND.sensor)
LATE = preload_by_name("late_pip")
DIGITS = ("index", "middle", "ring", "little", "thumb")
FIELDS = ("q", "qd", "tension", "elastic_tension", "excursion", "tendon_length", "block_displacement",
          "moment_arms", "torques")


def _duties(n_ch: int, ticks: int, seed: int, scripted: bool) -> np.ndarray:
    """(ticks, n_ch) duties: scripted = close at full duty, hold, pay out, close again (every stop and the
    stall); random = piecewise-constant random duties in [-1, 1] (held 1-200 ticks, some in the dead band)."""
    if scripted:
        seg = [1.0] * (ticks // 2) + [0.0] * (ticks // 8) + [-1.0] * (ticks // 8) + [0.6] * ticks
        return np.repeat(np.asarray(seg[:ticks])[:, None], n_ch, axis=1)
    rng = np.random.default_rng(seed)
    out = np.empty((ticks, n_ch))
    for c in range(n_ch):
        k = 0
        while k < ticks:
            hold = int(rng.integers(1, 300))
            d = rng.choice([rng.uniform(-1.0, 1.0), rng.uniform(0.0, 1.0), rng.uniform(-0.03, 0.03), 1.0, 1.0])
            out[k:k + hold, c] = d
            k += hold
    return out


def _bench(digit: str):
    sim = BulletSim(dt=HAND.dt, gravity=(0.0, -9.81, 0.0))
    body = sim.load_urdf(URDF_DIR / f"finger_{digit}.urdf")
    return sim, body


def _bench_channel(digit: str, skew=None) -> BankChannel:
    if digit == "thumb":
        return BankChannel("thumb_ip", THUMB_IP, HAND.thumb, None, CAL, ("t_ip", "t_pad"), skew)
    return BankChannel(digit, "finger", HAND.finger(digit), LATE, CAL, ("f_mcp", "f_pip", "f_pad"), skew)


def _record(bank: TendonBank, sim: BulletSim, duties: np.ndarray) -> dict:
    rows = {k: [] for k in FIELDS + ("codes", "counts")}
    for d in duties:
        bank.actuate(d)
        sim.step()
        codes, counts = bank.sense()
        rows["codes"].append(codes.copy())
        rows["counts"].append(counts.copy())
        for k in FIELDS:
            rows[k].append(np.array(getattr(bank, k), copy=True))
    return {k: np.asarray(v) for k, v in rows.items()}


def _assert_identical(a: dict, b: dict) -> None:
    for k in a:
        assert a[k].shape == b[k].shape, k
        diff = np.flatnonzero(~(a[k] == b[k]).reshape(len(a[k]), -1).all(axis=1))
        assert diff.size == 0, f"{k} differs first at tick {diff[0] if diff.size else None}"


# ----------------------------------------------------------------------------- the reference is PsfModule
@pytest.mark.parametrize("digit", DIGITS)
@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_one_channel_reference_bank_is_psf_module_bit_for_bit(digit, mu):
    duties = _duties(1, 1500, seed=DIGITS.index(digit), scripted=False)
    sim_a, body_a = _bench(digit)
    bank = TendonBank(sim_a, body_a, [_bench_channel(digit)], HAND, np.random.default_rng(3),
                      routing_friction=mu, backend="python")
    bank.reset()
    got = _record(bank, sim_a, duties)
    sim_b, body_b = _bench(digit)
    prefix = "t" if digit == "thumb" else "f"
    m = PsfModule(sim_b, body_b, prefix, HAND.thumb if digit == "thumb" else HAND.finger(digit), HAND,
                  None if digit == "thumb" else LATE, CAL, np.random.default_rng(3), routing_friction=mu)
    m.reset()
    rows = {k: [] for k in ("q", "tension", "excursion", "codes", "torques")}
    for d in duties[:, 0]:
        m.actuate(float(d))
        sim_b.step()
        code, count = m.sense()
        rows["q"].append(m.q)
        rows["tension"].append(m.tension)
        rows["excursion"].append(m.motor.excursion)
        rows["codes"].append((code, count))
        rows["torques"].append(m.torques)
    ref = {k: np.asarray(v) for k, v in rows.items()}
    assert np.array_equal(got["q"][:, 0], ref["q"])
    assert np.array_equal(got["tension"][:, 0], ref["tension"])
    assert np.array_equal(got["excursion"][:, 0], ref["excursion"])
    assert np.array_equal(np.stack([got["codes"][:, 0], got["counts"][:, 0]], axis=1), ref["codes"])
    assert np.array_equal(got["torques"][:, 0], ref["torques"])
    # the run did something: the tendon pulled, the ADC saw it
    assert got["tension"].max() > 5.0 and np.ptp(got["codes"]) > 50
    sim_a.close()
    sim_b.close()


def _hand_sim():
    sim = BulletSim(dt=HAND.dt)
    body = sim.load_urdf(URDF_DIR / "hand.urdf")
    return sim, body


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_five_channel_reference_bank_is_five_psf_modules_bit_for_bit(mu):
    duties = _duties(5, 1200, seed=11, scripted=False)
    sim_a, body_a = _hand_sim()
    bank = TendonBank.for_hand(sim_a, body_a, HAND, LATE, [CAL] * 5, np.random.default_rng(5), routing_friction=mu,
                               backend="python", skew=False)
    bank.reset()
    got = _record(bank, sim_a, duties)
    sim_b, body_b = _hand_sim()
    rng = np.random.default_rng(5)
    mods = [PsfModule(sim_b, body_b, name.split("_")[0], CHANNELS_BY_NAME[name].params(HAND), HAND,
                      None if name == "thumb_ip" else LATE, CAL, rng, routing_friction=mu) for name in PSF_CHANNELS]
    for m in mods:
        m.reset()
    q, codes = [], []
    for d in duties:
        for m, di in zip(mods, d):
            m.actuate(float(di))
        sim_b.step()
        codes.append([m.sense() for m in mods])
        q.append([m.q for m in mods])
    assert np.array_equal(got["q"], np.asarray(q))
    assert np.array_equal(np.stack([got["codes"], got["counts"]], axis=2), np.asarray(codes))
    sim_a.close()
    sim_b.close()


# ----------------------------------------------------------------------------- sampling skew
def test_skew_reads_the_block_displacement_interpolated_across_the_tick():
    """Slot 0 (skew 0) is the displacement one tick old; slot 2 (2/3300 s) d_t + 0.606 (d_{t+1} - d_t);
    the physics is untouched by the skew."""
    duties = _duties(1, 800, seed=0, scripted=True)
    sp = HAND.sensor
    scale = sp.v_ref / (sp.pot_length * sp.adc_lsb)
    runs = {}
    for skew in (None, 0.0, 2.0 / 3300.0):
        sim, body = _bench("middle")
        bank = TendonBank(sim, body, [_bench_channel("middle", skew)], HAND, None, sensor_noise=False,
                          backend="python")
        bank.reset()
        runs[skew] = _record(bank, sim, duties)
        sim.close()
    base = runs[None]
    for k in FIELDS:
        assert np.array_equal(runs[0.0][k], base[k]) and np.array_equal(runs[2.0 / 3300.0][k], base[k])
    d = base["block_displacement"][:, 0]
    d_prev = np.concatenate([[0.0], d[:-1]])
    assert np.array_equal(runs[0.0]["codes"][1:, 0], base["codes"][:-1, 0])  # one tick old
    frac = (2.0 / 3300.0) / HAND.dt
    expect = np.floor((sp.block_zero_position + (d_prev + frac * (d - d_prev))) * scale + 0.5)
    assert np.array_equal(runs[2.0 / 3300.0]["codes"][:, 0], np.clip(expect, 0, sp.adc_max_code))
    assert np.any(runs[2.0 / 3300.0]["codes"] != base["codes"])  # the skew is visible while the block moves


def test_for_hand_takes_the_channel_table_names_joints_and_skews():
    sim, body = _hand_sim()
    bank = TendonBank.for_hand(sim, body, HAND, LATE, [CAL] * 5, None, backend="python")
    assert bank.n == 5 and [c.name for c in bank.channels] == list(PSF_CHANNELS)
    names = {sim.client.getJointInfo(body, j)[1].decode(): j for j in range(sim.client.getNumJoints(body))}
    for c, js in zip(bank.channels, bank.joints):
        t = CHANNELS_BY_NAME[c.name]
        assert c.joints == t.joints + (t.pad_joint,) and js == tuple(names[j] for j in c.joints)
        assert c.sample_skew == t.sample_skew
    assert TendonBank.for_hand(sim, body, HAND, LATE, [CAL] * 5, None, backend="python",
                               skew=False).channels[1].sample_skew is None
    sim.close()


def test_extra_joints_are_read_in_the_same_call():
    sim, body = _hand_sim()
    cmc = sim.joint_indices(body)["thumb_cmc"]
    bank = TendonBank.for_hand(sim, body, HAND, LATE, [CAL] * 5, None, extra_joints=[cmc], backend="python")
    sim.client.resetJointState(body, cmc, 0.7, 0.1)
    bank.sense()
    assert bank.extra_q.tolist() == [0.7] and bank.extra_qd.tolist() == [0.1]
    sim.close()


# ----------------------------------------------------------------------------- validation
def test_bad_inputs_fail_with_clear_errors():
    sim, body = _bench("index")
    ch = _bench_channel("index")
    with pytest.raises(ValueError, match="backend"):
        TendonBank(sim, body, [ch], HAND, None, backend="fortran")
    with pytest.raises(TypeError, match="channels"):
        TendonBank(sim, body, [], HAND, None)
    with pytest.raises(ValueError, match="no joint"):
        TendonBank(sim, body, [dataclasses.replace(ch, joints=("a", "b", "c"))], HAND, None)
    with pytest.raises(ValueError, match="routing_friction"):
        TendonBank(sim, body, [ch], HAND, None, routing_friction=1.5)
    with pytest.raises(ValueError, match="beyond the tick"):
        TendonBank(sim, body, [_bench_channel("index", 0.002)], HAND, None)
    with pytest.raises(ValueError, match="sample_skew"):
        _bench_channel("index", -1.0)
    with pytest.raises(TypeError, match="SpringPreload"):
        BankChannel("index", "finger", HAND.finger("index"), None, CAL, ("f_mcp", "f_pip", "f_pad"))
    with pytest.raises(ValueError, match="preload must be None"):
        BankChannel("thumb_ip", THUMB_IP, HAND.thumb, LATE, CAL, ("t_ip", "t_pad"))
    with pytest.raises(ValueError, match="joints"):
        BankChannel("index", "finger", HAND.finger("index"), LATE, CAL, ("f_mcp", "f_pad"))
    with pytest.raises(ValueError, match="kind"):
        BankChannel("index", "wrist", HAND.finger("index"), LATE, CAL, ("f_mcp", "f_pip", "f_pad"))
    for backend in ("python", "c"):
        bank = TendonBank(sim, body, [ch], HAND, None, backend=backend)
        bank.reset()
        for bad in ([1.5], [math.nan], [0.0, 0.0]):
            with pytest.raises(ValueError):
                bank.actuate(bad)
    sim.close()


# ----------------------------------------------------------------------------- the compiled twin
def test_compiled_hypot_is_pythons_math_hypot():
    """CPython 3.11's compensated hypot, not libm's (they differ in the last bit on ~1 in 10^4 inputs of
    this scale) and not sqrt(x^2 + y^2)."""
    from envs._bank._tendon_bank import lib

    rng = np.random.default_rng(0)
    xs = rng.uniform(-0.1, 0.1, 200_000) * 10.0 ** rng.uniform(-4, 1, 200_000)
    ys = rng.uniform(-0.1, 0.1, 200_000) * 10.0 ** rng.uniform(-4, 1, 200_000)
    edge = [(0.0, 0.0), (0.0, -3.0), (5e-324, 1e-310), (1e300, 1e300), (math.inf, 1.0), (3.0, 4.0)]
    for x, y in list(zip(xs.tolist(), ys.tolist())) + edge:
        assert lib.tb_py_hypot(x, y) == math.hypot(x, y), (x, y)


@pytest.mark.parametrize("digit", DIGITS)
def test_compiled_tendon_path_is_tendon_path_bit_for_bit(digit):
    """Every joint angle of the RoM +- 10 deg, the MCP branch switches and 1 ulp either side of them."""
    from envs._bank._tendon_bank import ffi, lib
    from hand_urdf.tendon import TendonPath

    sim, body = _bench(digit)
    bank = TendonBank(sim, body, [_bench_channel(digit)], HAND, None, backend="c")
    c = bank._c._ch + 0  # a pointer to the channel
    params = bank.channels[0].params
    path = TendonPath(params)
    rom = params.ip_rom if digit == "thumb" else params.mcp_rom
    q1s = np.linspace(params.initial_angle - 0.17, rom + 0.17, 3001).tolist()
    for s in path._switches:
        q1s += [np.nextafter(s, -1.0), s, np.nextafter(s, 1.0)]
    q2s = np.random.default_rng(1).uniform(params.initial_angle - 0.17, rom + 0.17, len(q1s)).tolist()
    out = ffi.new("double[3]")
    for q1, q2 in zip(q1s, q2s):
        lib.tb_path(c, q1, q2, out, out + 1, out + 2)
        assert tuple(out) == path(q1, 0.0 if digit == "thumb" else q2), (q1, q2)
    sim.close()


def _pair(make, duties):
    """The same scene run by the reference and the compiled bank: their records."""
    runs = []
    for backend in ("python", "c"):
        sim, bank = make(backend)
        bank.reset()
        runs.append(_record(bank, sim, duties))
        sim.close()
    return runs


@pytest.mark.parametrize("digit", DIGITS)
@pytest.mark.parametrize("mu,skew,scripted", [(0.0, None, False), (0.3, 1.0 / 3300.0, False), (0.0, 0.0, True),
                                              (0.6, None, True)])
def test_compiled_bank_is_the_reference_bit_for_bit_on_every_bench_channel(digit, mu, skew, scripted):
    duties = _duties(1, 2500, seed=7 + DIGITS.index(digit), scripted=scripted)

    def make(backend):
        sim, body = _bench(digit)
        return sim, TendonBank(sim, body, [_bench_channel(digit, skew)], HAND, np.random.default_rng(9),
                               routing_friction=mu, backend=backend)

    ref, got = _pair(make, duties)
    _assert_identical(ref, got)
    assert ref["tension"].max() > 5.0


@pytest.mark.parametrize("mu,skew", [(0.0, True), (0.25, False)])
def test_compiled_bank_is_the_reference_bit_for_bit_on_the_hand(mu, skew):
    """Five channels on hand.urdf (with the thumb CMC as an extra joint), past a noise-block refill
    (4096 ticks)."""
    duties = _duties(5, 4300, seed=21, scripted=False)

    def make(backend):
        sim, body = _hand_sim()
        cmc = sim.joint_indices(body)["thumb_cmc"]
        return sim, TendonBank.for_hand(sim, body, HAND, LATE, [CAL] * 5, np.random.default_rng(4),
                                        routing_friction=mu, extra_joints=[cmc], backend=backend, skew=skew)

    ref, got = _pair(make, duties)
    _assert_identical(ref, got)


def test_the_compiled_extension_is_built_from_the_current_sources():
    from envs._bank.cbank import extension_is_current

    assert extension_is_current(), "rebuild: python -m pip install --no-deps --no-build-isolation -e ."


def test_one_joint_read_and_one_torque_write_per_tick(monkeypatch):
    calls = []
    for name in ("getJointStates", "setJointMotorControlArray", "getJointState", "setJointMotorControl2"):
        real = getattr(pb, name)

        def spy(*a, _real=real, _name=name, **k):
            calls.append((_name, a[2] if _name == "setJointMotorControlArray" else None))
            return _real(*a, **k)

        monkeypatch.setattr(pb, name, spy)
    for backend in ("python", "c"):
        for mu, expect in ((0.0, [pb.TORQUE_CONTROL]), (0.2, [pb.VELOCITY_CONTROL, pb.TORQUE_CONTROL])):
            sim, body = _hand_sim()
            bank = TendonBank.for_hand(sim, body, HAND, LATE, [CAL] * 5, None, routing_friction=mu, backend=backend)
            bank.reset()
            calls.clear()
            bank.actuate([0.5] * 5)
            sim.step()
            bank.sense()
            assert calls == [("setJointMotorControlArray", m) for m in expect] + [("getJointStates", None)]
            sim.close()


@pytest.mark.parametrize("finger,obj,mu", [("index", "adaptive", 0.0), ("thumb", "distal_only", 0.4)])
def test_finger_bench_runs_the_same_episode_on_either_backend(finger, obj, mu):
    """FingerBench's plant is the bank: the compiled default and the Python reference give the same
    observations and info, tick for tick, with contact, noise and randomisation on."""
    from envs.finger_bench import FingerBenchEnv

    duties = _duties(1, 1500, seed=3, scripted=False)[:, 0]
    runs = []
    for backend in ("python", "c"):
        env = FingerBenchEnv(finger=finger, obj=obj, randomise=True, routing_friction=mu, backend=backend)
        obs, info = env.reset(seed=12)
        rows = [(obs.tolist(), info)]
        for d in duties:
            obs, _, _, trunc, info = env.step(np.array([d], dtype=np.float32))
            rows.append((obs.tolist(), info))
            assert not trunc
        runs.append(rows)
        env.close()
    assert runs[0] == runs[1]
    assert max(info["force_distal"] for _, info in runs[1]) > 1.0  # the digit did reach the cylinder
