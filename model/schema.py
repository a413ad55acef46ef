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
}

#: Flat parameter names in vector order (the order of the runtime parameter vector).
PARAM_NAMES: tuple[str, ...] = tuple(n for names in SCHEMA.values() for n in names)

#: Flat parameter name -> the TOML table it belongs in.
TABLE_OF = {n: t for t, names in SCHEMA.items() for n in names}

#: Unit and one-line meaning of each parameter (the vehicle file's comments), for the FMU export's
#: modelDescription.xml (issue 27) and any other tool that labels a parameter.
PARAM_INFO: dict[str, tuple[str, str]] = {
    "rho": ("kg/m3", "density of the water"),
    "g": ("m/s2", "gravitational acceleration"),
    "m_h": ("kg", "hull mass without the counterweight"),
    "l_hx": ("m", "hull centre of gravity, x (eq. 7)"),
    "l_hy": ("m", "hull centre of gravity, y (eq. 7)"),
    "l_hz": ("m", "hull centre of gravity, z (eq. 7)"),
    "m_m": ("kg", "counterweight mass"),
    "I_xx": ("kg.m2", "roll inertia"),
    "I_yy": ("kg.m2", "pitch inertia (at x_m = 0)"),
    "I_zz": ("kg.m2", "yaw inertia (at x_m = 0)"),
    "x_m_min": ("m", "counterweight travel, aft end"),
    "x_m_max": ("m", "counterweight travel, forward end"),
    "x_m_rate_max": ("m/s", "counterweight (mass shifter) speed limit"),
    "counterweight_inertia": ("1", "1: the counterweight adds m_m x_m^2 to I_yy and I_zz; 0: constant (the paper)"),
    "V_fix": ("m3", "hull volume with the ballast cylinder full of water (eq. 4)"),
    "l_fix": ("m", "centre of buoyancy of V_fix, x (eq. 5)"),
    "S_c": ("m2", "ballast cylinder cross-section (eq. 4)"),
    "l_c": ("m", "ballast cylinder end position (eq. 4)"),
    "x_p": ("m", "ballast piston position (eqs. 4-6)"),
    "X_uu": ("kg/m", "axial drag X_u|u|"),
    "Y_vv": ("kg/m", "cross-flow drag Y_v|v|"),
    "Z_ww": ("kg/m", "cross-flow drag Z_w|w|"),
    "Y_rr": ("kg.m/rad2", "cross-flow drag Y_r|r|"),
    "Z_qq": ("kg.m/rad2", "cross-flow drag Z_q|q|"),
    "M_ww": ("kg", "cross-flow drag M_w|w|"),
    "N_vv": ("kg", "cross-flow drag N_v|v|"),
    "M_qq": ("kg.m2/rad2", "cross-flow drag M_q|q|"),
    "N_rr": ("kg.m2/rad2", "cross-flow drag N_r|r|"),
    "K_pp": ("kg.m2/rad2", "rolling drag K_p|p|"),
    "X_udot": ("kg", "added mass X_udot"),
    "Y_vdot": ("kg", "added mass Y_vdot"),
    "Z_wdot": ("kg", "added mass Z_wdot"),
    "Y_rdot": ("kg.m/rad", "added mass Y_rdot"),
    "Z_qdot": ("kg.m/rad", "added mass Z_qdot"),
    "M_wdot": ("kg.m", "added mass M_wdot"),
    "N_vdot": ("kg.m", "added mass N_vdot"),
    "M_qdot": ("kg.m2/rad", "added mass M_qdot"),
    "N_rdot": ("kg.m2/rad", "added mass N_rdot"),
    "K_pdot": ("kg.m2/rad", "added mass K_pdot"),
    "Z_uwl": ("kg/m", "body lift Z_uwl"),
    "Z_uwf": ("kg/m", "fin lift Z_uwf"),
    "Z_uqf": ("kg/rad", "fin lift Z_uqf"),
    "M_uwl": ("kg", "body lift moment M_uwl"),
    "M_uwf": ("kg", "fin lift moment M_uwf"),
    "M_uqf": ("kg.m/rad", "fin lift moment M_uqf"),
    "Y_uvl": ("kg/m", "body lift Y_uvl"),
    "Y_uvf": ("kg/m", "fin lift Y_uvf"),
    "Y_urf": ("kg/rad", "fin lift Y_urf"),
    "N_uvl": ("kg", "body lift moment N_uvl"),
    "N_uvf": ("kg", "fin lift moment N_uvf"),
    "N_urf": ("kg.m/rad", "fin lift moment N_urf"),
    "U0": ("m/s", "operating surge speed"),
    "n0": ("rev/s", "propeller speed that holds U0"),
    "K_T": ("N/(rev/s)2", "propeller thrust coefficient, X_prop = K_T n|n|"),
    "K_Q": ("N.m/(rev/s)2", "propeller torque coefficient, K_prop = K_Q n|n|"),
}
