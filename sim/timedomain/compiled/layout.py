"""The compiled kernel's tables: what each column of its arrays holds (plain constants, no numba).

Per instance (rows of P, float64): hydraulic, delay, controller, limiter, source, supply, bearing and
plant values.  Per lane (rows of LI int64 and LF float64): which instance it runs and its state.  The
SOS table holds each instance's four filter cascades (notch network, PID derivative, feedforward,
DPF), one section per row.  Recorded rows: REC (one row per instance-cycle, SIGNALS), QREC (the
engine's qpos per cycle), SREC (STEP_SIGNALS after every physics step).
"""

from __future__ import annotations

from engine_gimbal.control import SIGNAL_NAMES
from engine_gimbal.sim.signals import controller_key


def _columns(names: str) -> dict[str, int]:
    return {name: k for k, name in enumerate(names.split())}


# ---- per-instance parameters P[i, :]
P_NAMES = """
area viscous coulomb breakaway stribeck_v coulomb_v rated_current k_v p_tr g p_t c_int c_ext beta dead half_stroke
floor supply_nominal check_valve spool_order
sp_00 sp_01 sp_10 sp_11 sp_g0 sp_g1
spa_00 spa_01 spa_10 spa_11 spa_g0 spa_g1
spb_00 spb_01 spb_10 spb_11 spb_g0 spb_g1
lag switch_step switch_tau cpm
ctl_kind gain placement k_p kp_inner e_n k_i sup_lim str_lim taper_a taper_b taper_end
lim_on lim_stroke lim_step
cmd_shape cmd_amp cmd_omega cmd_arm inj_on inj_shape inj_amp inj_omega inj_arm
sup_kind sup_start sup_end sup_t0 sup_dur
bear_on bear_torque bear_ratio bear_vs bear_vc
arm rod_damping gimbal_damping gimbal_torque plant_half_stroke end_stop_expected
init_spool init_rate init_pa init_pb
start_0 start_1 start_2 start_3
"""
P = _columns(P_NAMES)
(AREA, VISCOUS, COULOMB, BREAKAWAY, STRIBECK_V, COULOMB_V, RATED_CURRENT, K_V, P_TR, G, P_T, C_INT, C_EXT, BETA, DEAD,
 HALF_STROKE, FLOOR, SUPPLY_NOMINAL, CHECK_VALVE, SPOOL_ORDER) = range(20)
SP, SPA, SPB = P["sp_00"], P["spa_00"], P["spb_00"]  # spool updates over dt, and the two parts of a split step
LAG, SWITCH_STEP, SWITCH_TAU, CPM = (P[k] for k in ("lag", "switch_step", "switch_tau", "cpm"))
(CTL_KIND, GAIN, PLACEMENT, K_P, KP_INNER, E_N, K_I, SUP_LIM, STR_LIM, TAPER_A, TAPER_B, TAPER_END) = (
    P[k] for k in "ctl_kind gain placement k_p kp_inner e_n k_i sup_lim str_lim taper_a taper_b taper_end".split())
LIM_ON, LIM_STROKE, LIM_STEP = P["lim_on"], P["lim_stroke"], P["lim_step"]
CMD, INJ_ON, INJ = P["cmd_shape"], P["inj_on"], P["inj_shape"]  # a waveform: shape, amplitude, omega, arm
SUP_KIND, SUP_START, SUP_END, SUP_T0, SUP_DUR = (P[k] for k in ("sup_kind", "sup_start", "sup_end", "sup_t0", "sup_dur"))
BEAR_ON, BEAR_TORQUE, BEAR_RATIO, BEAR_VS, BEAR_VC = (P[k] for k in ("bear_on", "bear_torque", "bear_ratio", "bear_vs",
                                                                    "bear_vc"))
ARM, ROD_DAMPING, GIMBAL_DAMPING, GIMBAL_TORQUE, PLANT_HALF_STROKE, END_STOP_EXPECTED = (
    P[k] for k in ("arm", "rod_damping", "gimbal_damping", "gimbal_torque", "plant_half_stroke", "end_stop_expected"))
INIT = P["init_spool"]  # spool, spool rate, p_a, p_b at the start
START = P["start_0"]  # per cascade: 1 if it starts in the steady state of its first sample (SosFilter start)
NP = len(P)

PROPORTIONAL, COMBINED = 0, 1  # ctl_kind
AFTER_SUM, ERROR = 0, 1  # placement
CONSTANT_SUPPLY, SUPPLY_CHANGE = 0, 1  # sup_kind

# ---- SOS cascades: SOS[i, cascade, section, :] and NSOS[i, cascade] sections
NOTCH, DERIVATIVE, FEEDFORWARD, DPF = range(4)
B0, B1, B2, A1, A2, FIRST_ORDER, DC = range(7)
SOS_WIDTH = 7

# ---- per-lane integers LI[j, :]
LI_NAMES = "inst cyc primed_0 primed_1 primed_2 primed_3 on_stop event reason info"
LI = _columns(LI_NAMES)
INST, CYC, PRIMED, ON_STOP, EVENT, REASON, INFO = (LI[k] for k in ("inst", "cyc", "primed_0", "on_stop", "event",
                                                                  "reason", "info"))
NLI = len(LI)
FINISHED, FATAL, END_STOP = 1, 2, 4  # LI[:, EVENT] bits; an END_STOP may come with FINISHED

# fatal reasons (LI[:, REASON]), in the order the watchdog overrides them (cosim.CoSimulation._watch)
ANGLE, PRESSURE, VELOCITY, NON_FINITE, CONTROL, MUJOCO = range(1, 7)  # MUJOCO + k: MUJOCO_FAULTS[k]

# ---- per-lane floats LF[j, :]
LF_NAMES = "spool rate p_a p_b current cc demand x_c lim_last integral before after p_supply"
LF = _columns(LF_NAMES)
(SPOOL, RATE, PA, PB, CURRENT, CC, DEMAND, XC, LIM_LAST, INTEGRAL, BEFORE, AFTER, P_SUPPLY) = range(len(LF))
NLF = len(LF)

# ---- lane addresses LANE[j, :] in the lanes' model
LANE_NAMES = "rod_q rod_v act body gimbal_v q_lo q_hi v_lo v_hi"
LANE = _columns(LANE_NAMES)
ROD_Q, ROD_V, ACT, BODY, GIMBAL_V, Q_LO, Q_HI, V_LO, V_HI = range(len(LANE))
NLANE = len(LANE)

# ---- recorded signals (the CycleRecorder's keys, in its order) and the StepRecorder's
SIGNALS = ("x_c", "x_p", "x_l1", "gimbal_angle", "current", "current_controller", "current_demand", "spool", "p_a",
           "p_b", "p_supply", "rod_force", "rod_velocity") + tuple(controller_key(k) for k in SIGNAL_NAMES)
(R_XC, R_XP, R_XL1, R_ANGLE, R_CURRENT, R_CC, R_DEMAND, R_SPOOL, R_PA, R_PB, R_PSUP, R_FORCE, R_VEL) = range(13)
R_CONTROL = 13  # then the controller's signals in control.SIGNAL_NAMES order
(C_E, C_P, C_I, C_D, C_FF, C_NIN, C_NOUT, C_DPF, C_G1, C_G2, C_G3, C_V) = range(12)
NSIG = len(SIGNALS)
STEP_SIGNALS = ("spool", "p_a", "p_b", "x_p", "rod_velocity", "p_supply", "current")  # cosim.StepRecorder.NAMES
NSTEP = len(STEP_SIGNALS)
S_CURRENT = STEP_SIGNALS.index("current")
