"""Materials and the map from elastic constants to lattice springs (MODEL.md section 2).

A :class:`Material` holds the continuum constants a user knows (density, Young's modulus,
Poisson's ratio, fracture energy, friction coefficient). :func:`springs` turns them into
the constants of the triangular lattice: normal and shear spring stiffness, particle mass
and moment of inertia. Everything is SI and per unit thickness (1 m).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True)
class Material:
    """Continuum constants of a brittle solid.

    density: kg/m3; youngs_modulus: Pa; poisson_ratio: 1; fracture_energy: J/m2 (G_c);
    friction_coefficient: 1 (Coulomb mu_f between particles that touch without a bond).
    """

    name: str
    density: float
    youngs_modulus: float
    poisson_ratio: float
    fracture_energy: float
    friction_coefficient: float = 0.3

    def as_dict(self) -> dict:
        return asdict(self)


PRESETS: dict[str, Material] = {
    # Polycrystalline alumina; G_c from K_Ic ~ 3.5 MPa m^0.5 (G = K^2 (1-nu^2)/E).
    "alumina": Material("alumina", 3900.0, 370e9, 0.22, 30.0, 0.3),
    # Silicon carbide (sintered), for comparison studies.
    "silicon_carbide": Material("silicon_carbide", 3200.0, 430e9, 0.17, 20.0, 0.3),
    # Boron carbide.
    "boron_carbide": Material("boron_carbide", 2510.0, 450e9, 0.17, 15.0, 0.3),
}


class MaterialError(ValueError):
    """A material the lattice cannot represent."""


@dataclass(frozen=True)
class Springs:
    """Lattice constants derived from a material at particle diameter ``d``.

    k_n, k_s: normal and shear spring stiffness, N/m (per m thickness);
    mass: kg; inertia: kg m2; lame_lambda, lame_mu: 2D Lame constants, Pa;
    c_l, c_s: long-wave longitudinal and shear speeds, m/s.
    """

    d: float
    k_n: float
    k_s: float
    mass: float
    inertia: float
    e_eff: float
    nu_eff: float
    lame_lambda: float
    lame_mu: float
    c_l: float
    c_s: float


def effective_constants(material: Material, plane: str = "strain") -> tuple[float, float]:
    """Return ``(E', nu')`` for plane strain (default) or plane stress."""
    e, nu = material.youngs_modulus, material.poisson_ratio
    if plane == "strain":
        return e / (1.0 - nu * nu), nu / (1.0 - nu)
    if plane == "stress":
        return e, nu
    raise MaterialError(f"plane must be 'strain' or 'stress', not {plane!r}")


def springs(material: Material, d: float, plane: str = "strain") -> Springs:
    """Map a material to the springs of a triangular lattice of spacing ``d``.

    k_n = E' / (sqrt(3) (1 - nu')),  k_s = k_n (1 - 3 nu') / (1 + nu'),
    m = rho (sqrt(3)/2) d^2,  I = m d^2 / 8.
    The map needs ``nu' <= 1/3`` (k_s >= 0); beyond it there is no lattice of this kind.
    """
    if not (material.density > 0 and material.youngs_modulus > 0 and d > 0):
        raise MaterialError("density, Young's modulus and particle diameter must be positive")
    e_eff, nu_eff = effective_constants(material, plane)
    limit = "1/4 (plane strain, nu' = nu/(1-nu))" if plane == "strain" else "1/3 (plane stress)"
    if nu_eff > 1.0 / 3.0 + 1e-12 or nu_eff <= -1.0:
        raise MaterialError(
            f"Poisson's ratio {material.poisson_ratio} of {material.name!r} gives nu' = "
            f"{nu_eff:.4f}; the lattice-spring model needs nu' <= 1/3, i.e. nu <= {limit}. "
            "Use a smaller Poisson's ratio (or plane = 'stress' if nu <= 1/3)."
        )
    k_n = e_eff / (SQRT3 * (1.0 - nu_eff))
    k_s = max(k_n * (1.0 - 3.0 * nu_eff) / (1.0 + nu_eff), 0.0)
    mass = material.density * (SQRT3 / 2.0) * d * d
    inertia = mass * d * d / 8.0
    lam = (SQRT3 / 4.0) * (k_n - k_s)
    mu = (SQRT3 / 4.0) * (k_n + k_s)
    c_l = math.sqrt((lam + 2.0 * mu) / material.density)
    c_s = math.sqrt(mu / material.density)
    return Springs(d, k_n, k_s, mass, inertia, e_eff, nu_eff, lam, mu, c_l, c_s)


def resolve_material(spec: dict) -> Material:
    """Build a material from a case's ``[material]`` section: a preset, optionally overridden."""
    spec = dict(spec)
    preset = spec.pop("preset", None)
    if preset is not None:
        if preset not in PRESETS:
            raise MaterialError(
                f"unknown material preset {preset!r}; known: {', '.join(sorted(PRESETS))}"
            )
        base = PRESETS[preset].as_dict()
    else:
        base = {"name": spec.get("name", "custom"), "friction_coefficient": 0.3}
    base.update(spec)
    missing = [
        k
        for k in ("density", "youngs_modulus", "poisson_ratio", "fracture_energy")
        if k not in base
    ]
    if missing:
        raise MaterialError(f"material needs a preset or explicit {', '.join(missing)}")
    return Material(**base)
