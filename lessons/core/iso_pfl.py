"""Power and force limiting (PFL) after ISO/TS 15066 (2016), Annex A: the speed at which a
robot may touch a body region.

Why a module of its own: the permitted speed is a small formula over a table of body regions,
read by the lesson, its tests and its Study guide alike.

Annex A models a transient contact as the robot's and the body region's kinetic energy, in
their relative motion, going into the body region's compression, a spring of stiffness k:

    ½ μ v_rel² = F² / (2k)   =>   v_rel,max = F_max / √(μ k),   μ = (1/m_H + 1/m_R)⁻¹

m_H is the body region's effective mass, m_R the robot's (half the mass of its moving parts
plus its payload, Annex A.3). F_max is the force the region may receive in a transient contact:
twice the quasi-static limit of Table A.2 for the regions below (the standard allows no
transient contact with the head, so it is not offered). The values are those of the annex's
tables A.2 (quasi-static force) and A.3 (spring constant, effective mass), rounded as printed
there; only force is used here, not pressure (which needs the contact area).

As a barrier: approaching at closing speed w, the robot can still brake to v_max before contact
when d >= (w² - v_max²) / (2 a_max). That is eq. (17) of the article with its distance shifted
by ``braking_room(v_max, a_max)``, so lesson 9 reuses ``BrakingDistance`` unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TRANSIENT_FACTOR = 2.0  # Table A.2: transient contact may reach twice the quasi-static force


@dataclass(frozen=True)
class BodyRegion:
    """One row of Annex A: quasi-static force limit [N], spring constant [N/m], mass [kg]."""

    label: str
    force_qs: float
    k: float
    mass: float


BODY_REGIONS: dict[str, BodyRegion] = {
    "hand": BodyRegion("hands and fingers", 140.0, 75e3, 0.6),
    "forearm": BodyRegion("lower arms and wrists", 160.0, 40e3, 2.0),
    "upper-arm": BodyRegion("upper arms and elbows", 150.0, 30e3, 3.0),
    "chest": BodyRegion("chest", 140.0, 25e3, 40.0),
    "abdomen": BodyRegion("abdomen", 110.0, 10e3, 40.0),
    "back": BodyRegion("back and shoulders", 210.0, 35e3, 40.0),
    "pelvis": BodyRegion("pelvis", 180.0, 25e3, 40.0),
}


def reduced_mass(m_h: float, m_r: float) -> float:
    """μ = m_H m_R / (m_H + m_R), the mass of the two bodies' relative motion."""
    if m_h <= 0 or m_r <= 0:
        raise ValueError("masses must be positive")
    return m_h * m_r / (m_h + m_r)


def permitted_speed(region: str, robot_mass: float) -> float:
    """v_rel,max = F_max / √(μ k) [m/s] for a transient contact with ``region``."""
    r = BODY_REGIONS[region]
    return TRANSIENT_FACTOR * r.force_qs / math.sqrt(reduced_mass(r.mass, robot_mass) * r.k)


def contact_energy(region: str) -> float:
    """F_max² / (2k) [J]: the energy the region may receive in a transient contact."""
    r = BODY_REGIONS[region]
    return (TRANSIENT_FACTOR * r.force_qs) ** 2 / (2.0 * r.k)


def moving_mass(model) -> float:
    """The mass of every body a Pinocchio model moves (all but the fixed base) [kg]: twice the
    m_R of Annex A.3 for an arm without payload."""
    return float(sum(inertia.mass for inertia in model.inertias[1:]))


def braking_room(v_max: float, a_max: float) -> float:
    """v_max² / (2 a_max): how far inside the contact point the shifted eq. (17) places its
    boundary, so that h >= 0 at contact means a closing speed of at most v_max."""
    return v_max * v_max / (2.0 * a_max)
