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

#: Parameter -> (unit, meaning), for the file-formats reference (``auvdepth.scripts.docs_formats``); a
#: test checks that every name of :data:`SCHEMA` has an entry. Hydrodynamic coefficients follow
#: Prestero (2001): e.g. X_uu is X_u|u|, Z_uwl the body's and Z_uwf the fins' part of Z_uw.
PARAM_INFO: dict[str, tuple[str, str]] = {
    "rho": ("kg/m³", "water density"), "g": ("m/s²", "gravity"),
    "m_h": ("kg", "hull mass without the counterweight (total m = m_h + m_m)"),
    "l_hx": ("m", "hull centre of mass, x (eq. 7)"), "l_hy": ("m", "hull centre of mass, y (eq. 7; Remark 2: "
                                                                 "the y_G that cancels the propeller torque)"),
    "l_hz": ("m", "hull centre of mass, z (eq. 7; positive down)"), "m_m": ("kg", "counterweight mass"),
    "I_xx": ("kg m²", "roll inertia"), "I_yy": ("kg m²", "pitch inertia (at x_m = 0)"),
    "I_zz": ("kg m²", "yaw inertia (at x_m = 0)"),
    "x_m_min": ("m", "counterweight travel, aft end"), "x_m_max": ("m", "counterweight travel, forward end"),
    "x_m_rate_max": ("m/s", "counterweight speed limit (`--rate` overrides it)"),
    "counterweight_inertia": ("-", "add the counterweight's point-mass inertia m_m x_m² to I_yy and I_zz"),
    "V_fix": ("m³", "hull volume with the ballast cylinder full of water (eq. 4)"),
    "l_fix": ("m", "centre of buoyancy of V_fix, x (eq. 5)"), "S_c": ("m²", "ballast cylinder cross-section"),
    "l_c": ("m", "ballast cylinder end position (and length)"),
    "x_p": ("m", "piston position, or \"neutral\": solved for B = W (eqs. 4, 6, 8)"),
    "X_uu": ("kg/m", "axial drag X_u|u|"), "Y_vv": ("kg/m", "sway drag Y_v|v|"), "Z_ww": ("kg/m", "heave drag Z_w|w|"),
    "Y_rr": ("kg m/rad²", "sway drag from yaw rate Y_r|r|"), "Z_qq": ("kg m/rad²", "heave drag from pitch rate Z_q|q|"),
    "M_ww": ("kg", "pitch moment from heave M_w|w|"), "N_vv": ("kg", "yaw moment from sway N_v|v|"),
    "M_qq": ("kg m²/rad²", "pitch damping M_q|q|"), "N_rr": ("kg m²/rad²", "yaw damping N_r|r|"),
    "K_pp": ("kg m²/rad²", "roll damping K_p|p|"),
    "X_udot": ("kg", "added mass, surge"), "Y_vdot": ("kg", "added mass, sway"), "Z_wdot": ("kg", "added mass, heave"),
    "Y_rdot": ("kg m/rad", "added mass, sway from yaw acceleration"),
    "Z_qdot": ("kg m/rad", "added mass, heave from pitch acceleration"),
    "M_wdot": ("kg m", "added mass, pitch from heave acceleration"),
    "N_vdot": ("kg m", "added mass, yaw from sway acceleration"),
    "M_qdot": ("kg m²/rad", "added inertia, pitch"), "N_rdot": ("kg m²/rad", "added inertia, yaw"),
    "K_pdot": ("kg m²/rad", "added inertia, roll"),
    "Z_uwl": ("kg/m", "body lift, heave"), "Z_uwf": ("kg/m", "fin lift, heave"),
    "Z_uqf": ("kg/rad", "fin lift, heave from pitch rate"), "M_uwl": ("kg", "body lift moment, pitch"),
    "M_uwf": ("kg", "fin lift moment, pitch"), "M_uqf": ("kg m/rad", "fin lift moment, pitch from pitch rate"),
    "Y_uvl": ("kg/m", "body lift, sway"), "Y_uvf": ("kg/m", "fin lift, sway"),
    "Y_urf": ("kg/rad", "fin lift, sway from yaw rate"), "N_uvl": ("kg", "body lift moment, yaw"),
    "N_uvf": ("kg", "fin lift moment, yaw"), "N_urf": ("kg m/rad", "fin lift moment, yaw from yaw rate"),
    "U0": ("m/s", "operating speed (the law's U0 of eq. 18b)"), "n0": ("rev/s", "propeller speed that holds U0"),
    "K_T": ("N/(rev/s)²", "propeller thrust coefficient: X_prop = K_T n|n|"),
    "K_Q": ("N m/(rev/s)²", "propeller torque coefficient: K_prop = K_Q n|n|"),
    "Y_uudr": ("kg/(m rad)", "rudder side force per u² δ_r: Y_rud = Y_uudr u_r² δ_r (eq. 3b, Prestero)"),
    "N_uudr": ("kg/rad", "rudder yaw moment per u² δ_r: N_rud = N_uudr u_r² δ_r (eq. 3f, Prestero)"),
    "delta_r_max": ("rad", "rudder travel, ± (the heading autopilot's limit)"),
    "delta_r_rate_max": ("rad/s", "rudder servo rate limit"),
}

#: The optional ``[envelope]`` table: the depth envelope the supervisor keeps the vehicle in
#: (control/supervisor.py).  Not model parameters (not in the runtime vector): key -> (unit, meaning).
#: Give ``z_max``, or ``bottom_depth`` with ``min_altitude`` (z_max = bottom_depth - min_altitude), not both.
ENVELOPE_INFO: dict[str, tuple[str, str]] = {
    "z_min": ("m", "shallowest allowed depth (surface margin; `--z-min` overrides it)"),
    "z_max": ("m", "deepest allowed depth (`--z-max` overrides it)"),
    "bottom_depth": ("m", "depth of the bottom: with `min_altitude`, z_max = bottom_depth - min_altitude"),
    "min_altitude": ("m", "least altitude over the bottom (with `bottom_depth`)"),
}
