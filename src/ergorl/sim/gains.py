"""PD gain sets of the AMP humanoid and their per-subject scaling.

Base sets (per joint group, for the 48.9 kg / 1.61 m reference body), from
``../shared/reference/humanoid.md`` section 1c:

* ``"ase"``: ``nv-tlabs/ASE`` ``ase/data/assets/mjcf/amp_humanoid.xml`` (commit ``28952a3``).
  The default: it is the set that lets the reference body stand on all-zero targets.
* ``"isaacgymenvs"``: ``isaac-sim/IsaacGymEnvs`` ``assets/mjcf/amp_humanoid.xml`` (``aeed298``),
  the best-supported guess at Isaac Lab's (unconfirmed) USD gains; its ankles (2 x 200 N m/rad)
  are weaker than the gravity stiffness m g h ~ 417 N m/rad, so the body falls.

``kp`` is the position-actuator stiffness (N m/rad), ``kd`` the damping (N m s/rad: actuator
``kv`` inside the clamped drive and/or passive joint damping, :data:`DEFAULT_DAMPING_IN_DRIVE`),
``armature`` the joint armature (kg m^2) and ``torque_limit`` the actuator forcerange (N m; the
MJCF motor ``gear``, which the Isaac code reads as ``motor_efforts``).

Scaling to a subject of mass m and height scale h (both relative to the reference body)::

    kp           = kp_ref           * (m/m_ref) * (h/h_ref)          gravity torque m g h
    kd           = kd_ref           * (m/m_ref) * (h/h_ref)**1.5     same damping ratio:
                                                                      kd / 2 sqrt(kp I), I ~ m h^2
    armature     = armature_ref     * (m/m_ref) * (h/h_ref)**2       inertia m h^2
    torque_limit = torque_limit_ref * (m/m_ref) * (h/h_ref) * sigma  sigma: strength modulation

``sigma`` (strength) modulates the torque limits only; see :func:`strength_modulation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from collections.abc import Mapping

from ergorl.body.norms import default_strength_index

JOINT_GROUPS: tuple[str, ...] = ("abdomen", "neck", "shoulder", "elbow", "hip", "knee", "ankle")


@dataclass(frozen=True)
class JointGains:
    """PD gains and limits of one joint group (applies to each of its hinges)."""

    kp: float
    kd: float
    armature: float
    torque_limit: float

    def stiffened(self, factor: float, damping: float = 1.0) -> "JointGains":
        """kp and armature times ``factor``, kd times ``damping`` (torque limits unchanged).

        ``factor`` gives a stiffer servo with the same explicit-stiffness stability margin
        kp h^2 / armature at 1/120 s. kd is set apart because it lives on the joint as passive
        damping, which the torque limit does not clamp (PhysX clamps the whole drive torque):
        a joint cannot move faster than ``torque_limit / kd`` against it."""
        return JointGains(kp=self.kp * factor, kd=self.kd * damping, armature=self.armature * factor,
                          torque_limit=self.torque_limit)

    def with_armature_floor(self, floor: float, timestep_s: float) -> "JointGains":
        """Armature raised to at least ``floor * kp * timestep_s**2`` (``floor`` 0: unchanged)."""
        return JointGains(kp=self.kp, kd=self.kd, armature=max(self.armature, floor * self.kp * timestep_s**2),
                          torque_limit=self.torque_limit)

    def scaled(self, scale: "GainScale") -> "JointGains":
        """These gains scaled to another body."""
        return JointGains(kp=self.kp * scale.kp, kd=self.kd * scale.kd,
                          armature=self.armature * scale.armature,
                          torque_limit=self.torque_limit * scale.torque_limit)


def _gain_table(rows: Mapping[str, tuple[float, float, float, float]]) -> Mapping[str, JointGains]:
    assert tuple(rows) == JOINT_GROUPS, "a gain table must list every joint group in order"
    return MappingProxyType({group: JointGains(*values) for group, values in rows.items()})


# (kp, kd, armature, torque limit) per group; humanoid.md section 1c.
ASE_GAINS = _gain_table({
    "abdomen": (1000.0, 100.0, 0.02, 200.0),
    "neck": (100.0, 10.0, 0.01, 50.0),
    "shoulder": (400.0, 40.0, 0.02, 100.0),
    "elbow": (300.0, 30.0, 0.01, 70.0),
    "hip": (500.0, 50.0, 0.02, 200.0),
    "knee": (500.0, 50.0, 0.02, 150.0),
    "ankle": (400.0, 40.0, 0.01, 90.0),
})
ISAACGYMENVS_GAINS = _gain_table({
    "abdomen": (600.0, 60.0, 0.025, 125.0),
    "neck": (50.0, 5.0, 0.017, 20.0),
    "shoulder": (200.0, 20.0, 0.02, 70.0),
    "elbow": (150.0, 15.0, 0.015, 60.0),
    "hip": (300.0, 30.0, 0.02, 125.0),
    "knee": (300.0, 30.0, 0.02, 100.0),
    "ankle": (200.0, 20.0, 0.01, 50.0),
})
GAIN_SETS: Mapping[str, Mapping[str, JointGains]] = MappingProxyType(
    {"ase": ASE_GAINS, "isaacgymenvs": ISAACGYMENVS_GAINS})
DEFAULT_GAIN_SET = "ase"
# The workflow's defaults (config keys humanoid.stiffness and humanoid.damping), measured in the
# README: kp x 3 holds quiet standing to ~4 mm drift; kd stays the base set's (any share of it
# left as passive joint damping caps the speed at torque_limit / (share x kd): 2-5 rad/s for all
# of it, 0.7-1.7 at kd x 3).
DEFAULT_STIFFNESS = 3.0
DEFAULT_DAMPING = 1.0
# MuJoCo applies a position actuator's kp explicitly (implicitfast treats only velocity terms
# implicitly; PhysX solves the whole drive implicitly), so a servo is stable at step h only while
# kp h^2 / M stays well below 1, M the joint's inertia. The light foot made the ankles 2.6-2.8:
# their soles rocked and chattered on the floor and the body hopped off stiff ankles under the
# slightest target noise. The armature is floored at this multiple of kp h^2 (kp h^2 / M <= 0.5);
# it is a numerical device for the explicit servo at 1/120 s, not a rotor: with a foot planted the
# body's inertia about the ankle is ~50 kg m^2, so balance and tracking are unchanged. README, "Gains".
DEFAULT_ARMATURE_FLOOR = 2.0
# Share of kd that acts inside the clamped drive (actuator kv, as PhysX clamps the whole drive
# torque); the rest is passive joint damping, which the torque limit does not clamp. Passive
# damping caps a joint's speed at torque_limit / kd (2-5 rad/s): the demonstrations' faster
# phases (21-24 % of stoop, squat and reach frames, the arms and knees up to 3x the cap) then
# lagged until the body tipped. In the drive the damping saturates with the spring, so the
# joint can follow them. Once explicit, a saturated drive's kv diverged without the armature
# floor (humanoid.md section 3); with it, random full-range targets stay finite. README, "Gains".
DEFAULT_DAMPING_IN_DRIVE = 1.0

# Strength index (1.0 = reference male of 75 kg) follows ergorl.body.norms: sex factor times
# (mass / 75 kg)^(2/3) (muscle cross-section ~ mass^(2/3)). The reference body (48.9 kg, a male
# CMU-mocap humanoid) is taken as a male of its mass: (48.9 / 75)^(2/3) = 0.752.
# Bounds of the strength modulation, so that a very weak or strong index cannot make the body
# unable to stand or give it torque limits far above the base set's proportions.
STRENGTH_MODULATION_BOUNDS = (0.5, 1.5)


def expected_strength_index(mass_kg: float) -> float:
    """Strength index of a male of this mass (the allometric norm of ergorl.body.norms)."""
    return default_strength_index(mass_kg, "male")


def strength_modulation(strength_index: float | None, mass_kg: float) -> float:
    """Torque-limit factor ``sigma`` of a subject, relative to the reference body.

    Torque limits already grow with m g h, so the strength index enters only through its ratio
    to what a reference-proportioned (male) body of the same mass would have:
    ``sigma = (s / s_ref) / (m / m_ref)^(2/3) = s / expected_strength_index(m)``. Without
    this normalisation mass would be counted twice. With the default indices of
    ergorl.body.norms, sigma is the sex factor (male 1.0, neutral 0.83, female 0.67).
    ``None`` (no index) gives 1.
    """
    if strength_index is None:
        return 1.0
    low, high = STRENGTH_MODULATION_BOUNDS
    return min(max(strength_index / expected_strength_index(mass_kg), low), high)


@dataclass(frozen=True)
class GainScale:
    """Multipliers that carry the reference body's gains over to a subject."""

    kp: float
    kd: float
    armature: float
    torque_limit: float

    @classmethod
    def for_body(cls, mass_ratio: float, height_ratio: float, strength: float = 1.0) -> "GainScale":
        """Scale for a body ``mass_ratio`` times as heavy and ``height_ratio`` times as tall."""
        gravity = mass_ratio * height_ratio  # gravity torque scale m g h
        return cls(kp=gravity, kd=mass_ratio * height_ratio**1.5,
                   armature=mass_ratio * height_ratio**2, torque_limit=gravity * strength)


UNIT_SCALE = GainScale(1.0, 1.0, 1.0, 1.0)


def gain_set(name: str) -> Mapping[str, JointGains]:
    """A base gain set by name (``"ase"`` or ``"isaacgymenvs"``)."""
    try:
        return GAIN_SETS[name]
    except KeyError:
        raise ValueError(f"unknown gain set {name!r}; choose one of {sorted(GAIN_SETS)}") from None
