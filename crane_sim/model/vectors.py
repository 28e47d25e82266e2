"""The flat vectors the kernels share: the parameter vector p and the auxiliary outputs aux.

Each field is named and documented once here; the P_* and AUX_* offsets the kernels read are
derived from the layouts. A model's own parameters are a block of PARAMS (its module packs
them, crane_sim.model.registry); a model's state layout lives in its module.
"""
from __future__ import annotations

from crane_sim.model.layout import Layout

PARAMS = Layout(
    ('gravity', 1, 'g, m/s^2'),
    ('heel', 3, 'boom heel pivot in the platform frame, m'),
    ('cylinder_a', 1, 'heel to the luffing cylinder lower pin, m'),
    ('cylinder_beta', 1, 'lower pin angle below the horizontal, rad'),
    ('cylinder_d', 1, 'heel to the cylinder upper pin, m'),
    ('rope_k', 1, 'rope stiffness, N/m'),
    ('rope_c', 1, 'rope damping, N s/m'),
    ('mass', 1, 'load mass m, kg'),
    ('hook_offset', 3, 'hook-up point r_h in the body frame, m'),
    ('rope_model', 1, 'RopeModel'),
    ('load_model', 1, 'LoadModel'),
    ('orientation', 1, 'Orientation'),
    ('baumgarte', 1, 'Baumgarte frequency of the rigid rope, rad/s'),
    ('min_cos_theta', 1, 'smallest |cos(Theta)| accepted with Bryant angles'),
    ('inertia_c', 9, 'J_C row-major, kg m^2'),
    ('inertia_c_inv', 9, 'inverse of J_C, 1/(kg m^2)'),
    ('inertia_h', 9, 'J_H (about the hook-up point) row-major, kg m^2'),
    ('inertia_h_inv', 9, 'inverse of J_H'),
    # four_slings (loads/four_slings.py)
    ('hook_mass', 1, 'hook block mass m_K, kg'),
    ('sling_k', 1, 'sling stiffness k_s, N/m'),
    ('sling_c', 1, 'sling damping c_s, N s/m'),
    ('sling_length', 1, 'unstretched sling length l_s, m'),
    ('corners', 12, 'the four top corners r_i in the body frame, m, (+,+), (-,+), (-,-), (+,-)'),
    # air drag and wind (wind.py)
    ('drag_on', 1, '1 with air drag, 0 without'),
    ('wind_mean', 1, 'W_mean, m/s'),
    ('wind_dir', 2, '(cos, sin) of psi_w, the direction the air moves towards'),
    ('gust_speed', 1, 'W_gust, m/s'),
    ('gust_start', 1, 't_g, s'),
    ('gust_duration', 1, 'T_g, s'),
    ('box_drag', 3, '1/2 rho C_d times the face areas (b c, a c, a b), kg/m'),
    ('block_drag', 1, '1/2 rho C_d,K pi d_K^2 / 4 of the hook block, kg/m'),
    ('wind_live_on', 1, "1 while a live wind (the node's topic) overrides the configured one"),
    ('wind_live', 3, 'the live wind velocity, world, m/s'),
    # rope torsion (torsion.py)
    ('torsion_on', 1, '1 with the rope torsion spring and damper, 0 without'),
    ('torsion_k', 1, 'k_t, N m/rad'),
    ('torsion_c', 1, 'c_t, N m s/rad'),
    # the crane on its outriggers (outriggers.py)
    ('stability_on', 1, '1 with the stability outputs, 0 without'),
    ('pads', 2, "x_o, y_o: half the pads' spacings along world x and y, m"),
    ('part_mass', 5, 'carrier, superstructure, boom base, boom fly, luffing cylinder, kg'),
    ('carrier_position', 3, "the carrier's centre of gravity, world, m"),
    ('superstructure_position', 3, "the superstructure's, platform frame, m"),
    ('rated_fraction', 1, 'f_r: the share of P_tip rated'),
    ('limiter_on', 1, '1 with the load moment limiter, 0 without'),
    ('limiter_limit', 1, 'u_lim: the limiter is active from u >= this'),
    ('limiter_hysteresis', 1, 'it stays active until u < u_lim - this'),
    ('limiter_state', 1, '1 while the load moment limiter is active (drives.limit_load_moment '
     'keeps it)'),
)
"""Layout of the parameter vector p."""

P_G = PARAMS.offset('gravity')
P_HEEL = PARAMS.offset('heel')
P_CYL_A = PARAMS.offset('cylinder_a')
P_CYL_BETA = PARAMS.offset('cylinder_beta')
P_CYL_D = PARAMS.offset('cylinder_d')
P_K = PARAMS.offset('rope_k')
P_C = PARAMS.offset('rope_c')
P_MASS = PARAMS.offset('mass')
P_RH = PARAMS.offset('hook_offset')
P_ROPE = PARAMS.offset('rope_model')
P_LOAD = PARAMS.offset('load_model')
P_ORIENT = PARAMS.offset('orientation')
P_BAUM = PARAMS.offset('baumgarte')
P_MIN_COS = PARAMS.offset('min_cos_theta')
P_JC = PARAMS.offset('inertia_c')
P_JC_INV = PARAMS.offset('inertia_c_inv')
P_JH = PARAMS.offset('inertia_h')
P_JH_INV = PARAMS.offset('inertia_h_inv')
P_HOOK_MASS = PARAMS.offset('hook_mass')
P_SLING_K = PARAMS.offset('sling_k')
P_SLING_C = PARAMS.offset('sling_c')
P_SLING_L = PARAMS.offset('sling_length')
P_CORNERS = PARAMS.offset('corners')
P_DRAG_ON = PARAMS.offset('drag_on')
P_WIND_MEAN = PARAMS.offset('wind_mean')
P_WIND_DIR = PARAMS.offset('wind_dir')
P_GUST = PARAMS.offset('gust_speed')
P_GUST_T0 = PARAMS.offset('gust_start')
P_GUST_T = PARAMS.offset('gust_duration')
P_BOX_DRAG = PARAMS.offset('box_drag')
P_BLOCK_DRAG = PARAMS.offset('block_drag')
P_WIND_LIVE_ON = PARAMS.offset('wind_live_on')
P_WIND_LIVE = PARAMS.offset('wind_live')
P_TORSION_ON = PARAMS.offset('torsion_on')
P_TORSION_K = PARAMS.offset('torsion_k')
P_TORSION_C = PARAMS.offset('torsion_c')
P_STABILITY_ON = PARAMS.offset('stability_on')
P_PAD = PARAMS.offset('pads')
P_PART_MASS = PARAMS.offset('part_mass')
P_CARRIER_POS = PARAMS.offset('carrier_position')
P_SUPER_POS = PARAMS.offset('superstructure_position')
P_RATED = PARAMS.offset('rated_fraction')
P_LIMITER_ON = PARAMS.offset('limiter_on')
P_LIMIT = PARAMS.offset('limiter_limit')
P_HYSTERESIS = PARAMS.offset('limiter_hysteresis')
P_LIMITER_STATE = PARAMS.offset('limiter_state')
N_P = PARAMS.size

AUX = Layout(
    ('tension', 1, 'rope tension T, N'),
    ('stretch', 1, 'rope elongation e, m (the constraint violation for the rigid rope)'),
    ('stretch_rate', 1, "e', m/s"),
    ('constraint_drift', 1, 'rigid rope: largest |dist - l| removed by projection since the '
     'last output'),
    ('sling_tension', 4, 'four_slings: T_1..T_4, N'),
    ('sling_stretch', 4, 'four_slings: e_1..e_4, m'),
    ('drag', 3, 'air drag on the load (world), N'),
    ('block_drag', 3, 'air drag on the hook block (world), N'),
    ('wind', 3, 'wind velocity in effect (world), m/s'),
    ('rope_torque', 3, "the rope's torque on the load about the hook-up point (world), N m"),
)
"""Layout of the auxiliary outputs of the right-hand side (forces are not part of the state)."""

AUX_TENSION = AUX.offset('tension')
AUX_STRETCH = AUX.offset('stretch')
AUX_STRETCH_RATE = AUX.offset('stretch_rate')
AUX_DRIFT = AUX.offset('constraint_drift')
AUX_SLING_T = AUX.offset('sling_tension')
AUX_SLING_E = AUX.offset('sling_stretch')
AUX_DRAG = AUX.offset('drag')
AUX_BLOCK_DRAG = AUX.offset('block_drag')
AUX_WIND = AUX.offset('wind')
AUX_ROPE_TORQUE = AUX.offset('rope_torque')
N_AUX = AUX.size
