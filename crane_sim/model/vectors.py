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
N_P = PARAMS.size

AUX = Layout(
    ('tension', 1, 'rope tension T, N'),
    ('stretch', 1, 'rope elongation e, m (the constraint violation for the rigid rope)'),
    ('stretch_rate', 1, "e', m/s"),
    ('drift', 1, 'rigid rope: largest |dist - l| removed by projection since the last output'),
)
"""Layout of the auxiliary outputs of the right-hand side (forces are not part of the state)."""

AUX_TENSION = AUX.offset('tension')
AUX_STRETCH = AUX.offset('stretch')
AUX_STRETCH_RATE = AUX.offset('stretch_rate')
AUX_DRIFT = AUX.offset('drift')
N_AUX = AUX.size
