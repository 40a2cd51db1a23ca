"""The paper's published figures the reproduction report compares against.

Chavez, F. R. and Schmidt, D. K., "Analytical Aeropropulsive/Aeroelastic Hypersonic-Vehicle
Model with Dynamic Analysis", J. Guidance, Control, and Dynamics 17(6), 1994: Table 5 and
Fig. 6 as restated (OCR-repaired) in docs/model/04-dynamics.md §§7-9, and the closing claims
of its dynamic analysis (docs/analysis.md §3). The test suite keeps its own copy
(tests/reference.py) and checks that the two agree.
"""

# row: (aerodynamics, engine thrust, exhaust gas, total)
TABLE5 = {
    "X_M": (-3541.7, 1235.4, 152.74, -2153.6),
    "X_alpha": (-1318.5, 884.45, 74.581, -359.52),
    "X_q": (3.7685, -0.067617, -0.0057017, 3.6952),
    "X_eta": (-17.354, 15.437, 3.6713, 1.7540),
    "X_etadot": (0.064907, 0.0, 0.0, 0.064907),
    "Z_M": (-8379.4, 0.0, -419.64, -8799.0),
    "Z_alpha": (-3759.9, 0.0, -204.91, -3964.8),
    "Z_q": (15.115, 0.0, 0.015665, 15.130),
    "Z_eta": (-43.867, 0.0, -2.7139, -46.581),
    "Z_etadot": (0.26033, 0.0, 0.0, 0.26033),
    "M_M": (-23219.9, 13521.4, -847.976, -10546.5),
    "M_alpha": (64991.4, 9680.38, -414.061, 74257.7),
    "M_q": (-923.194, -0.740074, 0.0316553, -923.902),
    "M_eta": (1998.16, 168.955, 17.8631, 2184.98),
    "M_etadot": (-15.9548, 0.0, 0.0, -15.9548),
    "Q_M": (3265.5, 0.0, 51.158, 3316.7),
    "Q_alpha": (2145.1, 0.0, 24.980, 2170.1),
    "Q_q": (-16.574, 0.0, -0.0019097, -16.576),
    "Q_eta": (37.439, 0.0, 0.43598, 37.875),
    "Q_etadot": (-0.28641, 0.0, 0.0, -0.28641),
    "X_delta": (-979.07, 0.0, 0.0, -979.07),
    "X_AD": (0.0, -75178.4, -6649.8, -81828.3),
    "X_T0": (0.0, 6.1943, 0.22297, 6.4173),
    "Z_delta": (-981.81, 0.0, 0.0, -981.81),
    "Z_AD": (0.0, 0.0, 18270.3, 18270.3),
    "Z_T0": (0.0, 0.0, -0.61259, -0.61259),
    "M_delta": (-40530.6, 0.0, 0.0, -40530.6),
    "M_AD": (0.0, -822832.9, 36918.9, -785914.0),
    "M_T0": (0.0, 67.7973, -1.23788, 66.5595),
    "Q_delta": (0.0, 0.0, 0.0, 0.0),
    "Q_AD": (0.0, 0.0, -2227.30, -2227.30),
    "Q_T0": (0.0, 0.0, 0.0746804, 0.0746804),
}

# Fig. 6 open-loop eigenvalues (rad/s), as printed: (real, imag, number of printed decimals)
FIG6 = {
    "mode1": (-0.002, 0.057, 3),
    "mode2": (-0.55, 16.46, 2),
    "mode4": (-2.5, 0.0, 1),
    "mode5": (2.31, 0.0, 2),
}


#: The paper's closing claims: percent change of a quantity for a 10 % change of a force part.
CLAIMS: dict[tuple[str, str], float] = {
    ("aero", "short-period frequency"): 34.0,
    ("aero", "elastic frequency"): 14.0,
    ("aero", "elastic damping"): 50.0,
    ("thrust", "short-period frequency"): 11.0,
}
