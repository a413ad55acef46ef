"""The vehicle parameter schema: canonical names, their TOML tables, the vector order.

Imports nothing: every other module of the package may use it.  The names are
those of ``docs/reference/parameter-names.md`` (SI units).
"""

from __future__ import annotations

#: Table -> parameter names, in the order of the resolved parameter vector.
SCHEMA: dict[str, tuple[str, ...]] = {
    "environment": ("rho", "g"),
    "rigid_body": ("m_h", "l_hx", "l_hy", "l_hz", "m_m", "I_xx", "I_yy", "I_zz"),
    "counterweight": ("x_m_min", "x_m_max", "x_m_rate_max", "counterweight_inertia"),
    "ballast": ("V_fix", "l_fix", "S_c", "l_c", "x_p"),
    "drag": ("X_uu", "Y_vv", "Z_ww", "Y_rr", "Z_qq", "M_ww", "N_vv", "M_qq", "N_rr", "K_pp"),
    "added_mass": ("X_udot", "Y_vdot", "Z_wdot", "Y_rdot", "Z_qdot", "M_wdot", "N_vdot",
                   "M_qdot", "N_rdot", "K_pdot"),
    "lift": ("Z_uwl", "Z_uwf", "Z_uqf", "M_uwl", "M_uwf", "M_uqf",
             "Y_uvl", "Y_uvf", "Y_urf", "N_uvl", "N_uvf", "N_urf"),
    "propeller": ("U0", "n0", "K_T", "K_Q"),
    "rudder": ("Y_uudr", "N_uudr", "delta_r_max", "delta_r_rate_max"),
}

#: Flat parameter names in vector order (the order of the runtime parameter vector).
PARAM_NAMES: tuple[str, ...] = tuple(n for names in SCHEMA.values() for n in names)

#: Flat parameter name -> the TOML table it belongs in.
TABLE_OF = {n: t for t, names in SCHEMA.items() for n in names}
