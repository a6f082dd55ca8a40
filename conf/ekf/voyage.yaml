# The process noise for voyage logs: the force noise 1/100 of the earlier zigzag default, because voyage forces
# change slowly (README "Voyage data"), in prime units (ekf.units): the SI values that were measured on the
# synthetic KASS-proxy voyage, converted at the KASS-proxy's L, d and U0, so they scale to any other ship. R comes
# from each data config or from the log (R.source=auto), since voyage logs carry no sensor sigmas. Only these
# keys, so that it goes on top of any ekf option: `ekf=voyage` (on ekf/default), or `- /ekf/voyage@ekf` in a
# data config's defaults list (as conf/data/*.yaml do).
Q:
  u: 5.68e-05
  v: 5.68e-05
  r: 9.289e-05
  x: 2.769e-05
  y: 2.769e-05
  psi: 4.529e-05
  X: [9.118e-09, 1.87e-07, 3.836e-05]
  Y: [9.118e-08, 1.87e-06, 0.0003836]
  N: [5.575e-09, 1.143e-07, 2.345e-05]
