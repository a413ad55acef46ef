"""Units and meanings of the controller's settings and diagnostics, for generated interfaces.

The standalone C99 export (``auvdepth.codegen.embed``: its header comments) and the autopilot FMU
(:mod:`.cosim_autopilot`: its modelDescription.xml) describe the same gains and diagnostics with
these words.
"""

from __future__ import annotations

#: Setting name -> (unit, meaning): the gains of every exportable law, then the controller options.
CONFIG_DOC = {
    "k1": ("1/s", "depth error gain (eq. 18b)"),
    "k2": ("1/s", "pitch error gain (eq. 22b)"),
    "k3": ("1/s", "pitch-rate error gain (eq. 26)"),
    "L": ("1/s", "NDO gain (eq. 14)"),
    "U0": ("m/s", "operating surge speed in theta_d (eq. 18b)"),
    "theta_max": ("rad", "bound of the desired pitch (theta_max tanh(...), rate-aware law)"),
    "u_min": ("m/s", "floor of the surge speed dividing theta_d (rate-aware law)"),
    "T_preview": ("s", "preview window of the reference's sink rate in theta_d (rate-aware law)"),
    "dt": ("s", "control period: time between calls of auvdepth_step"),
    "x_m_rate_max": ("m/s", "counterweight speed limit (moves at most x_m_rate_max*dt per step)"),
    "use_ndo": ("-", "1: feed d_hat into eq. 26; 0: without NDO (ignored by the 'backstepping' export, and by the "
                "rate-aware one, whose L = 0 switches the NDO off)"),
    "g_q_min": ("1/(m s^2)", "guard: |g_q| is kept >= g_q_min so eq. 26 stays finite"),
    "fq_scale": ("-", "factor on the model's f_q (1 = nominal; model-error studies, Fig. 9-10)"),
    "gq_scale": ("-", "factor on the model's g_q (1 = nominal)"),
    # The heading autopilot (control/heading.py) and the depth envelope's supervisor (control/supervisor.py).
    "heading_on": ("-", "1: the heading autopilot sets the rudder; 0: rudder held at 0 (the paper's vehicle)"),
    "psi_d": ("rad", "heading to hold (0 = north, clockwise positive, as x[AUVDEPTH_IX_PSI])"),
    "K_psi": ("rad/rad", "rudder per heading error ssa(psi - psi_d)"),
    "K_r": ("rad/(rad/s)", "rudder per yaw rate r (the damping that stabilises the sway/yaw mode)"),
    "K_psi_i": ("rad/(rad s)", "rudder per integrated heading error (frozen while the rudder is limited)"),
    "envelope_on": ("-", "1: the supervisor keeps the vehicle in [z_min, z_max]; 0: it never acts"),
    "z_min": ("m", "envelope's shallowest depth (surface margin, z positive down)"),
    "z_max": ("m", "envelope's deepest depth (> z_min)"),
    "envelope_margin_s": ("s", "margin added to the shifter's travel time to level in the supervisor's prediction"),
    "envelope_push": ("-", "share of the travel beyond level the supervisor drives to (0: level, 1: the end)"),
}
#: Diagnostic name -> meaning (units: ``closed_loop.OUTPUT_UNITS``).
DIAG_DOC = {
    "z_d": "desired depth (reference table at t)",
    "z_d_dot": "rate of the desired depth",
    "e": "depth error z - z_d (eq. 16)",
    "theta_d": "virtual pitch command (eq. 18b)",
    "theta_d_dot": "rate of theta_d",
    "alpha": "pitch error theta - theta_d (eq. 18a)",
    "beta": "pitch-rate error q - q_d (eq. 22a)",
    "q_d": "virtual pitch-rate command (eq. 22b)",
    "q_d_dot": "rate of q_d",
    "f_q": "depth-plane model term f_q (eq. 12)",
    "g_q": "depth-plane model term g_q (eq. 12, guarded)",
    "d_hat": "NDO disturbance estimate F_hat + L q (eq. 14)",
    "saturated": "1 if the travel or rate limit changed the command of eqs. 26 and 7",
    "guard": "1 if the |g_q| guard was active",
    "x_G_cmd": "desired centre of gravity x (eq. 26)",
    "x_m_cmd": "counterweight command of eq. 7 inverted, before the rate and travel limits",
    "psi_err": "heading error ssa(psi - psi_d) of the autopilot",
    "delta_r_cmd": "the autopilot's rudder command, before the rudder's rate and travel limits",
    "delta_r": "rudder angle to apply (rate- and travel-limited; eqs. 3b, 3f)",
    "supervisor": "+1 while the supervisor holds the vehicle off the surface (z_min), -1 off z_max, 0 not acting",
}
