"""The platform as an MJCF model for MuJoCo, generated from `PlatformParams`.

Bodies, in the chassis frame (``base_link``: x forward, z up, origin at the
centre at axle height ``R`` above the floor)::

    chassis (free joint) ── wheel0..2 (hinge) ── wheelI_rollerKK (hinge) x rollers_per_wheel

Wheel i. ``kinematics.py`` has wheel i's rim speed ``R omega_i = s_i x' + c_i y'
+ L theta'``; at ``theta = 0`` its drive direction is ``(s_i(0), c_i(0))``, the
counter-clockwise tangent of the circle of radius L at angle ``2 pi i / 3``,
and the ``L theta'`` term puts the wheel at ``L (cos, sin)(2 pi i / 3)``. Its
hinge axis points *inward*: a wheel turning by ``+omega`` about ``-r_hat``
rolls its centre along ``(-r_hat) x z_hat = +tangent``, the sign the project
counts (so the joint angle is the encoder angle as it is).

Rollers. Convex "lemon" meshes: surfaces of revolution about the roller's
axis whose section through the axle is the rim's own arc of radius ``R``;
axes tangent to the rim, alternating between two rows either side of the
wheel's mid-plane (a double omni wheel), each on its own hinge along its axis
with a little damping. So the wheel rolls along its drive direction and its
rollers roll along its axle. Capsules or ellipsoids would not do: their
section is curved far more tightly than the rim, so as the wheel turns the
contact walks away from under the axle (about half a roller pitch, ~5 mm at
20 rollers) and turning the wheel on under a load ``W`` then takes ``W`` times
that, ~0.2 N·m at 40 N, half the drives' stall torque: the wheels jam. For
the same reason the rows must cover the rim without gaps (a gap ``g`` takes
``W g / 2`` to roll out of): a roller is ``roller_length`` long, or
`COVER_MARGIN` pitches if that is longer. What is left of the bumps: the
facets of the mesh (a lever of < 0.1 mm, `LEMON_AXIAL`) and the contact
stepping sideways between the rows at each roller (``±offset`` along the
axle). Only rollers touch anything, and only the floor. That is
``RollerShape.LENS``; ``RollerShape.GAPPED`` makes each roller `ROLLER_GAP`
shorter than the pitch, so the wheel bumps over a gap at every roller (a
lever of ``ROLLER_GAP / 2``, ``W ROLLER_GAP / 2`` of torque at the edge).

Mass. ``body_mass`` is the whole robot: each wheel assembly takes
`WHEEL_MASS_SHARE` of it (hub and rollers), the chassis the rest, placed so
the total centre of mass is at ``com_offset`` (at `COM_HEIGHT` above the
axles), and its yaw inertia set so the robot's total inertia about the vertical
through that centre is ``yaw_inertia``. The wheel hinge's armature is
``wheel_inertia`` less the spin inertia of the modelled hub and rollers, so
each wheel's total spin inertia is ``J`` (wheel plus reflected rotor).
"""

import math

import numpy as np

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.platform.description import RollerShape

TIMESTEP = 0.001          # [s] model step; contacts' time constant is >= 2 of them
COM_HEIGHT = 0.03         # [m] centre of mass above the axles (not in PlatformParams)
WHEEL_MASS_SHARE = 0.02   # of body_mass, per wheel assembly
HUB_SHARE = 0.7           # of a wheel assembly's mass; the rest is rollers
FLOOR_MU_MAX = 5.0        # mu = inf ("never slips") becomes this: no slip at these forces
CONTACT_SOLREF = (0.004, 1.0)  # [s, -] contact time constant, damping ratio
ROLLER_DAMPING_SHARE = 1e-3    # lateral drag at 1 m/s as a share of the weight
ROLLER_ARMATURE_SHARE = 1e-3   # roller spin inertia as a share of body_mass r_mid^2
COVER_MARGIN = 1.05       # rollers at least this times the pitch: no gaps around the rim
ROLLER_GAP = 0.002        # [m] between neighbouring rollers of the gapped shape
LEMON_AROUND = 64         # mesh vertices around a roller's axis
LEMON_AXIAL = 96          # mesh rings along a roller
LIFT_HEIGHT = 0.2         # [m] axle height of the fixed ("lifted") chassis


def wheel_angle(i):
    """Return the angle of wheel ``i`` around the centre [rad] (0, 120°, 240°)."""
    return 2.0 * math.pi * i / 3.0


def roller_shape(params):
    """Return ``(half_length, r_mid, rho, offset)`` of a roller [m].

    ``half_length`` is half the roller's length: ``roller_length / 2``, or
    more if the rollers would not cover the rim (`COVER_MARGIN`); for the
    gapped shape half of the pitch less `ROLLER_GAP`;
    ``r_mid`` the roller's radius at its middle, ``rho = R - r_mid`` the
    distance of its axis from the wheel axle and ``offset`` the distance of
    each row from the wheel's mid-plane along the axle.
    """
    r_big = params.geometry.R
    pitch = 2.0 * math.pi * r_big / int(params.rollers_per_wheel)
    if params.roller_shape is RollerShape.GAPPED:
        half = 0.5 * (pitch - ROLLER_GAP)
    else:
        half = 0.5 * max(params.roller_length, COVER_MARGIN * pitch)
    half = min(half, 0.5 * r_big)
    r_mid = min(2.0 * half / 3.0, r_big / 4.0)
    return half, r_mid, r_big - r_mid, 1.05 * r_mid


def lemon_vertices(params, n_around=LEMON_AROUND, n_axial=LEMON_AXIAL):
    """Return the vertices of one roller mesh, shape (n_around * (n_axial + 1), 3) [m].

    A surface of revolution about the roller's z axis whose section through
    the axle is the arc of radius ``R`` about it: ``r(s) = sqrt(R^2 - s^2) -
    rho`` at axial position ``s``.
    """
    half, _, rho, _ = roller_shape(params)
    r_big = params.geometry.R
    s = np.linspace(-half, half, n_axial + 1)
    r = np.sqrt(r_big * r_big - s * s) - rho
    b = np.linspace(0.0, 2.0 * math.pi, n_around, endpoint=False)
    rings = [np.stack([ri * np.cos(b), ri * np.sin(b), np.full_like(b, si)], axis=1)
             for si, ri in zip(s, r)]
    return np.concatenate(rings)


def _roller_tensor(mass, half, r_mid, axis):
    """Inertia of a roller (as a cylinder) about its centre, axis ``axis``: (tensor, spin, tr)."""
    i_spin = 0.5 * mass * r_mid * r_mid
    i_tr = mass * (3.0 * r_mid * r_mid + 4.0 * half * half) / 12.0
    t = np.outer(axis, axis)
    return i_tr * (np.eye(3) - t) + i_spin * t, i_spin, i_tr


def roller_frames(params):
    """Yield ``(k, position (3,), axis (3,))`` of each roller in its wheel's frame [m].

    The wheel frame has x along the axle (outward), z up. Roller ``k`` sits at
    ``2 pi k / n`` around the axle, even ones in the outer row, odd ones in
    the inner row, as on a double omni wheel.
    """
    n = int(params.rollers_per_wheel)
    _, _, rho, offset = roller_shape(params)
    for k in range(n):
        psi = 2.0 * math.pi * k / n
        side = offset if k % 2 == 0 else -offset
        yield (k, np.array([side, rho * math.cos(psi), rho * math.sin(psi)]),
               np.array([0.0, -math.sin(psi), math.cos(psi)]))


def mass_layout(params):
    """Place the masses: every part but the chassis, then the chassis to match the totals.

    Returns
    -------
    dict
        ``hub`` (mass [kg], radius, half width [m]), ``roller`` (mass [kg],
        spin and transverse inertia [kg·m²]), ``armature`` (3,) [kg·m²] of the
        wheel hinges, and ``chassis`` (mass [kg], centre of mass (3,) [m] and
        principal ``(ixx, iyy, izz)`` [kg·m²]) in the chassis frame.

    Raises
    ------
    ParameterError
        If ``wheel_inertia`` or ``yaw_inertia`` is smaller than what the
        wheels' modelled parts alone already have.
    """
    m_tot = params.body_mass
    n = int(params.rollers_per_wheel)
    half, r_mid, rho, offset = roller_shape(params)
    m_wheel = WHEEL_MASS_SHARE * m_tot
    m_hub, m_roll = HUB_SHARE * m_wheel, (1.0 - HUB_SHARE) * m_wheel / n
    r_hub, w_hub = rho - r_mid, offset
    hub = np.diag([0.5 * m_hub * r_hub ** 2] + [m_hub * (3 * r_hub ** 2 + 4 * w_hub ** 2)
                                                 / 12.0] * 2)
    _, i_spin, i_tr = _roller_tensor(m_roll, half, r_mid, np.array([0.0, 0.0, 1.0]))
    # Spin inertia about the axle: hub disc plus the ring of rollers (parallel axes).
    spin = hub[0, 0] + n * (m_roll * rho * rho + i_tr)
    armature = tuple(params.wheel_inertia * f - spin for f in params.inertia_factors)
    if min(armature) <= 0.0:
        raise ParameterError("wheel_inertia", params.wheel_inertia,
                             f"times each inertia factor must exceed the modelled wheel "
                             f"parts' {spin:.3g} kg·m²")
    # Parts in the chassis frame: (mass, position (3,), inertia tensor about own centre).
    parts = []
    for i in range(3):
        a = wheel_angle(i)
        rot = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                        [0.0, 0.0, 1.0]])
        centre = params.geometry.L * rot[:, 0]
        parts.append((m_hub, centre, rot @ hub @ rot.T))
        for _, pos, axis in roller_frames(params):
            tensor, _, _ = _roller_tensor(m_roll, half, r_mid, axis)
            parts.append((m_roll, centre + rot @ pos, rot @ tensor @ rot.T))
    m_ch = m_tot - sum(p[0] for p in parts)
    com = np.array([params.com_offset[0], params.com_offset[1], COM_HEIGHT])
    com_ch = (m_tot * com - sum(p[0] * p[1] for p in parts)) / m_ch

    def about_com(mass, pos, tensor):
        return tensor[2, 2] + mass * ((pos[0] - com[0]) ** 2 + (pos[1] - com[1]) ** 2)

    share = sum(about_com(*p) for p in parts) + about_com(m_ch, com_ch, np.zeros((3, 3)))
    izz = params.yaw_inertia - share
    if izz <= 0.0:
        raise ParameterError("yaw_inertia", params.yaw_inertia,
                             f"must exceed the wheels' share {share:.3g} kg·m² about the"
                             " centre of mass")
    # Roll/pitch inertia: that of a disc 0.1 m thick with this yaw inertia.
    ixy = 0.5 * izz + m_ch * 0.1 ** 2 / 12.0
    return {"hub": (m_hub, r_hub, w_hub), "roller": (m_roll, i_spin, i_tr),
            "armature": armature, "chassis": (m_ch, com_ch, (ixy, ixy, izz))}


def _vec(v, digits=9):
    return " ".join(f"{x:.{digits}g}" for x in v)


def _wheel_xml(params, i, layout, damping, friction):
    """MJCF of wheel ``i``: hub, hinge (and motor) ``wheel{i}``, rollers ``wheel{i}_rollerKK``."""
    a = wheel_angle(i)
    m_hub, r_hub, w_hub = layout["hub"]
    m_roll, i_spin, i_tr = layout["roller"]
    r_mid = roller_shape(params)[1]
    hub_ax = 0.5 * m_hub * r_hub ** 2
    hub_tr = m_hub * (3 * r_hub ** 2 + 4 * w_hub ** 2) / 12.0
    weight = params.body_mass * 9.81
    # Lateral drag d v / r_mid^2 = ROLLER_DAMPING_SHARE * weight at v = 1 m/s.
    r_damp = ROLLER_DAMPING_SHARE * weight * r_mid * r_mid
    r_arm = ROLLER_ARMATURE_SHARE * params.body_mass * r_mid * r_mid
    big_l = params.geometry.L
    out = [f'<body name="wheel{i}" pos="{_vec((big_l * math.cos(a), big_l * math.sin(a), 0))}"'
           f' euler="0 0 {a:.12g}">',
           f'  <inertial pos="0 0 0" mass="{m_hub:.9g}"'
           f' diaginertia="{_vec((hub_ax, hub_tr, hub_tr))}"/>',
           f'  <joint name="wheel{i}" type="hinge" axis="-1 0 0"'
           f' armature="{layout["armature"][i]:.9g}" damping="{damping:.9g}"'
           f' frictionloss="{friction:.9g}"/>',
           f'  <geom type="cylinder" size="{r_hub:.6g} {w_hub:.6g}" zaxis="1 0 0"'
           ' contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>']
    for k, pos, axis in roller_frames(params):
        name = f"wheel{i}_roller{k:02d}"
        out += [f'  <body name="{name}" pos="{_vec(pos)}" zaxis="{_vec(axis)}">',
                f'    <inertial pos="0 0 0" mass="{m_roll:.9g}"'
                f' diaginertia="{_vec((i_tr, i_tr, i_spin))}"/>',
                f'    <joint name="{name}" type="hinge" axis="0 0 1"'
                f' damping="{r_damp:.9g}" armature="{r_arm:.9g}"/>',
                '    <geom type="mesh" mesh="roller" class="roller"/>',
                '  </body>']
    out.append('</body>')
    return out


def build_mjcf(params, wheel_damping=(0.0, 0.0, 0.0), wheel_friction=(0.0, 0.0, 0.0),
               lifted=False, timestep=TIMESTEP):
    """Return the MJCF text of the platform.

    Parameters
    ----------
    params : PlatformParams
    wheel_damping : sequence of 3 float
        Damping of each wheel hinge [N·m·s/rad] (viscous friction, and the
        back-EMF when the motor model folds it in).
    wheel_friction : sequence of 3 float
        Coulomb friction of each wheel hinge [N·m] (MuJoCo ``frictionloss``: a
        wheel stays put under a smaller torque).
    lifted : bool
        Fix the chassis in the air at `LIFT_HEIGHT` (no free joint): the
        wheels spin free, as on a bench.
    timestep : float
        Model step [s].

    Returns
    -------
    str
        MJCF with joints ``wheel0..2`` (and motors of the same names, gear 1,
        torque [N·m]), ``wheelI_rollerKK`` and, unless lifted, the free joint
        ``chassis``.
    """
    layout = mass_layout(params)
    m_ch, com_ch, (ixx, iyy, izz) = layout["chassis"]
    mu = min(float(params.friction_coefficient), FLOOR_MU_MAX)
    r_big, big_l = params.geometry.R, params.geometry.L
    z0 = LIFT_HEIGHT if lifted else r_big
    lines = [
        '<mujoco model="omni_polar_platform">',
        '<compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'<option timestep="{timestep:.9g}" integrator="implicitfast" cone="elliptic"'
        ' impratio="10" solver="Newton" iterations="30" ls_iterations="20" tolerance="1e-9"/>',
        '<default><default class="roller"><geom condim="3" contype="2" conaffinity="0"'
        f' friction="{mu:.6g} 0 0" solref="{_vec(CONTACT_SOLREF)}" rgba="0.1 0.1 0.1 1"/>'
        '</default></default>',
        f'<asset><mesh name="roller" vertex="{_vec(lemon_vertices(params).ravel(), 7)}"/></asset>',
        '<worldbody>',
        f'<geom name="floor" type="plane" size="0 0 0.1" contype="1" conaffinity="2"'
        f' condim="3" friction="{mu:.6g} 0 0" solref="{_vec(CONTACT_SOLREF)}"/>',
        f'<body name="chassis" pos="0 0 {z0:.9g}">',
    ]
    if not lifted:
        lines.append('<freejoint name="chassis"/>')
    lines += [f'<inertial pos="{_vec(com_ch)}" mass="{m_ch:.9g}"'
              f' diaginertia="{_vec((ixx, iyy, izz))}"/>',
              f'<geom type="cylinder" size="{big_l * 0.8:.6g} 0.01" pos="0 0 {COM_HEIGHT:.6g}"'
              ' contype="0" conaffinity="0" rgba="0.6 0.6 0.7 1"/>']
    for i in range(3):
        lines += _wheel_xml(params, i, layout, wheel_damping[i], wheel_friction[i])
    lines += ['</body>', '</worldbody>', '<actuator>']
    lines += [f'<motor name="wheel{i}" joint="wheel{i}" gear="1"/>' for i in range(3)]
    lines += ['</actuator>', '</mujoco>']
    return "\n".join(lines)
