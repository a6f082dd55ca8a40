# KVLCC2 L7 model (7 m, scale 1/45.714). Source: Yasukawa & Yoshimura (2015), J. Mar. Sci. Technol. 20:37-52
# (Y&Y15), Table 1 (the "L7 model" column). The MMG coefficients are the non-dimensional set of Tables 2-4, which
# Y&Y15 obtained from captive tests of this model and apply at full scale too: taken whole from kvlcc2.yaml
# through the defaults list (the prime system makes them independent of scale). Speed and rudder rate are the
# full-scale values Froude-scaled (factor sqrt(320/7)), as a free-running model test is run.
defaults:
  - kvlcc2
  - _self_

name: kvlcc2_l7
label: KVLCC2 L7 model (7 m, Yasukawa & Yoshimura 2015)
L: 7.00                  # Y&Y15 Table 1, L7 model L_pp [m]
B: 1.27                  # Y&Y15 Table 1 [m]
d: 0.46                  # Y&Y15 Table 1, draught [m]
rho: 1000.0              # ASSUMED fresh water of a model basin [kg/m^3]
displacement: 3.27       # Y&Y15 Table 1 [m^3]; m = rho * displacement
x_G: 0.25                # Y&Y15 Table 1, forward of midship [m]
k_zz: 1.75               # 0.25 L, as at full scale (Y&Y15 sec. 4) [m]
U0_kn: 2.2918            # 1.179 m/s: 15.5 kn Froude-scaled (Fn 0.142) [kn]
rudder_rate_deg_s: 15.82 # 2.34 deg/s Froude-scaled [deg/s]
D_P: 0.216               # Y&Y15 Table 1 [m]
H_R: 0.345               # Y&Y15 Table 1 [m]
A_R: 0.0539              # Y&Y15 Table 1 [m^2]
