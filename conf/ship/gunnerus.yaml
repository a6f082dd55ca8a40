# Gunnerus-proxy v1: a small vessel (29 m) for the cross-ship benchmark. NO published MMG coefficients of a
# 10-30 m vessel were found to cite, so this is a proxy in the manner of the KASS-proxy: the real main
# particulars of R/V Gunnerus (NTNU research vessel, IMO 9371361, as built 2006, before its 2019 lengthening;
# source: the ship's data in de.wikipedia.org "Gunnerus (Schiff)") with ALL non-dimensional MMG coefficients of
# KVLCC2 (Yasukawa & Yoshimura 2015, taken whole from kvlcc2.yaml) and a single propeller and rudder sized from
# KVLCC2's ratios. The real Gunnerus has two azimuth pods: its forces and maneuvers are NOT those of this proxy.
# Mass and inertia are ESTIMATED from the main dimensions (pine.ship.estimate_mass_properties).
defaults:
  - kvlcc2
  - _self_

name: gunnerus
label: Gunnerus-proxy v1 (R/V Gunnerus particulars, KVLCC2 coefficients)
L: 28.90                 # L_pp [m] (L_oa 31.25 m)
B: 9.90                  # [m]
d: 2.70                  # maximum draught [m]
displacement: null       # not published: estimated from C_b below
C_b: 0.55                # ASSUMED block coefficient (m = rho C_b L B d)
k_zz: null               # ASSUMED 0.25 L (the estimate's default)
x_G: 0.0                 # ASSUMED at midship
U0_kn: 10.0              # service speed [kn]
rudder_rate_deg_s: 5.0   # ASSUMED small-vessel steering gear (35 to -35 deg in 14 s) [deg/s]
D_P: 0.8905              # (9.86/320) L: KVLCC2 D_P/L ratio [m]
H_R: 2.0510              # (15.8/20.8) d: KVLCC2 H_R/d ratio [m]
A_R: 1.3189              # 112.5/(320*20.8) L d: KVLCC2 A_R/(L d) ratio [m^2]
