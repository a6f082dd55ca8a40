# MMG time-domain simulation (pine.simulator.simulate)
dt: 0.1          # output grid [s] (paper: 0.1 s)
rtol: 1.0e-9     # DOP853 tolerances; switches are located by solver events, not rounded to dt
atol: 1.0e-9
U0_kn: null      # approach speed [kn]; null = the ship's U0_kn
n_rps: null      # propeller revolutions [rps]; null = self-propulsion point at U0
psi0_deg: 0.0    # initial heading [deg]
