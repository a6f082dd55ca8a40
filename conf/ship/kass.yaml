# KASS-proxy v1. The KASS hydrodynamic coefficients of the paper's source (Nguyen et al. 2022) are not
# public. This ship has the paper's Table 1 particulars with every KVLCC2 non-dimensional coefficient
# (Yasukawa & Yoshimura 2015) and propeller/rudder sized from KVLCC2 ratios. Absolute forces cannot match
# the paper's figures; the method and the comparisons between methods can.
_target_: pine.ship.Ship
_convert_: all
name: kass
label: KASS-proxy v1
L: 163.55                # paper Table 1, full scale [m]
B: 44.60                 # paper Table 1 [m]
d: 9.32                  # paper Table 1, draft T [m]
rho: 1025.0              # sea water [kg/m^3]
m: 3.65e+7               # paper Table 1 [kg]
x_G: 0.0                 # paper Table 1 [m]
k_zz: 53.97              # paper Table 1, radius of gyration [m]: I_zz = m k_zz^2 (x_G = 0)
U0_kn: 15.5              # paper sec. 3, design speed [kn]
rudder_rate_deg_s: 2.34  # KVLCC2 full-scale value (Y&Y15 sec. 4); KASS's is not published
D_P: 5.0394              # (9.86/320) L: KVLCC2 D_P/L ratio [m]
H_R: 7.0796              # (15.8/20.8) d: KVLCC2 H_R/d ratio [m]
A_R: 25.7635             # 112.5/(320*20.8) L d: KVLCC2 A_R/(L d) ratio [m^2]
mmg:                     # all from KVLCC2, Y&Y15 Tables 2-4 (see kvlcc2.yaml)
  R0: 0.022
  X_vv: -0.040
  X_vr: 0.002
  X_rr: 0.011
  X_vvvv: 0.771
  Y_v: -0.315
  Y_r: 0.083
  Y_vvv: -1.607
  Y_vvr: 0.379
  Y_vrr: -0.391
  Y_rrr: 0.008
  N_v: -0.137
  N_r: -0.049
  N_vvv: -0.030
  N_vvr: -0.294
  N_vrr: 0.055
  N_rrr: -0.013
  m_x: 0.022
  m_y: 0.223
  J_z: 0.011
  k0: 0.2931
  k1: -0.2753
  k2: -0.1385
  t_P: 0.220
  w_P0: 0.40
  x_P: -0.48
  t_R: 0.387
  a_H: 0.312
  x_H: -0.464
  x_R: -0.5
  epsilon: 1.09
  kappa: 0.50
  l_R: -0.710
  gamma_R_minus: 0.395
  gamma_R_plus: 0.640
  f_alpha: 2.747
  wake_model: yasukawa2015
  C1: 2.0
  C2_plus: 1.6
  C2_minus: 1.1
