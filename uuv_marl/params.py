"""Hydrodynamic parameter sets of the 5-DOF UUV model (paper eq. (2), docs/model.md, Parameters).

Two named sets are provided:

``"completed"`` (default)
    The paper's values, with the missing and unphysical coefficients completed as
    documented in docs/model.md, Parameters (Z_ẇ = Y_v̇, a torpedo-sized pitch inertia, symmetric
    heave/pitch damping, the Munk moment, neutral buoyancy with z_b = -0.05 m).
``"paper-literal"``
    The values exactly as printed in Section 5 of the paper.  With I_y = 20 and
    M_q̇ = +7 the pitch inertia is 13 kg m², Z_ẇ = +2 is a *positive* added mass, and the
    coefficients the paper does not print are zero.  It is kept as a regression switch so that users
    can see why it was not used (the heave-pitch mode explodes).

Parameters are packed into a flat ``float64`` vector (index constants below) so that the
same numba kernels can read plant parameters per vehicle, e.g. with per-episode
plant-model mismatch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

import numpy as np

G = 9.81

# Index constants of the packed parameter vector (order of the dataclass fields).
(
    M,
    X_UD,
    Y_VD,
    Z_WD,
    I_Y,
    M_QD,
    I_Z,
    N_RD,
    Y_UR,
    Z_UQ,
    X_UU,
    X_VV,
    X_WW,
    X_QQ,
    Y_UV,
    Y_VV,
    Z_UW,
    Z_WW,
    N_UV,
    N_VV,
    N_UR,
    M_QQ,
    M_UQ,
    M_UW,
    Z_G,
    Z_B,
    W_,
    B_,
) = range(28)
N_PARAMS = 28

#: Indices of the hydrodynamic coefficients (added masses and damping) that plant-model
#: mismatch scales; mass, inertia, geometry and weight/buoyancy are not scaled.
HYDRO_INDICES = np.array(
    [X_UD, Y_VD, Z_WD, M_QD, N_RD, Y_UR, Z_UQ, X_UU, X_VV, X_WW, X_QQ, Y_UV, Y_VV, Z_UW]
    + [Z_WW, N_UV, N_VV, N_UR, M_QQ, M_UQ, M_UW],
    dtype=np.int64,
)


@dataclass(frozen=True)
class VehicleParams:
    """Mass, inertia and hydrodynamic coefficients (SI units, Fossen/SNAME notation)."""

    m: float = 2234.5
    X_udot: float = -142.0
    Y_vdot: float = -1715.0
    Z_wdot: float = -1715.0
    I_y: float = 2000.0
    M_qdot: float = -1350.0
    I_z: float = 2000.0
    N_rdot: float = -1350.0
    Y_ur: float = 435.0
    Z_uq: float = 60.0
    X_uu: float = -35.4
    X_vv: float = -128.4
    X_ww: float = -50.4
    X_qq: float = 78.6
    Y_uv: float = -346.0
    Y_vv: float = -667.0
    Z_uw: float = -346.0
    Z_ww: float = -667.0
    N_uv: float = -686.0
    N_vv: float = 443.0
    N_ur: float = -1427.0
    M_qq: float = -1.2e4
    M_uq: float = -1427.0
    M_uw: float = 686.0
    z_g: float = 0.0
    z_b: float = -0.05
    W: float = 2234.5 * G
    B: float = 2234.5 * G

    def to_array(self) -> np.ndarray:
        """Pack into the flat vector read by the numba kernels."""
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=np.float64)

    @classmethod
    def from_array(cls, arr: np.ndarray) -> VehicleParams:
        arr = np.asarray(arr, dtype=np.float64)
        if arr.shape != (N_PARAMS,):
            raise ValueError(f"params: expected shape ({N_PARAMS},), got {arr.shape}")
        return cls(*(float(x) for x in arr))

    def replace(self, **kw) -> VehicleParams:
        return dataclasses.replace(self, **kw)

    # Derived added-mass terms of eq. (2)
    @property
    def m_u(self) -> float:
        return self.m - self.X_udot

    @property
    def m_v(self) -> float:
        return self.m - self.Y_vdot

    @property
    def m_w(self) -> float:
        return self.m - self.Z_wdot

    @property
    def m_q(self) -> float:
        return self.I_y - self.M_qdot

    @property
    def m_r(self) -> float:
        return self.I_z - self.N_rdot


COMPLETED = VehicleParams()

#: Exactly what Section 5 prints (Z_ẇ = +2, I_y = 20, M_q̇ = +7); every coefficient the
#: paper does not print (Z_uw, Z_|w|w, M_uq, M_uw, M_|q|q, z_g, z_b) is zero.
PAPER_LITERAL = VehicleParams(
    Z_wdot=2.0,
    I_y=20.0,
    M_qdot=7.0,
    Z_uw=0.0,
    Z_ww=0.0,
    M_qq=0.0,
    M_uq=0.0,
    M_uw=0.0,
    z_g=0.0,
    z_b=0.0,
)

PARAM_SETS: dict[str, VehicleParams] = {"completed": COMPLETED, "paper-literal": PAPER_LITERAL}


def get_params(name: str = "completed") -> VehicleParams:
    """Return a named parameter set (``"completed"`` or ``"paper-literal"``)."""
    try:
        return PARAM_SETS[name]
    except KeyError:
        raise ValueError(
            f"params: unknown parameter set {name!r}; allowed: {sorted(PARAM_SETS)}"
        ) from None


def cruise_drag(params: VehicleParams, u: float) -> float:
    """Surge drag d_u at straight, level flight with speed ``u`` (N)."""
    return -params.X_uu * u * abs(u)
