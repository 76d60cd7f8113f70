# PUMA 560, standard Denavit-Hartenberg parameters (Corke's model with d1 = 0).
# Link i transform: Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i).  Lengths in metres,
# alpha in radians (as multiples of pi), joint limits in degrees.
robot: puma560
base_frame: base_link
joints:
  - {name: waist,        a: 0.0,    d: 0.0,     alpha_pi:  0.5, limits_deg: [-160.0, 160.0]}
  - {name: shoulder,     a: 0.4318, d: 0.0,     alpha_pi:  0.0, limits_deg: [-45.0,  225.0]}
  - {name: elbow,        a: 0.0203, d: 0.15005, alpha_pi: -0.5, limits_deg: [-225.0,  45.0]}
  - {name: wrist_roll,   a: 0.0,    d: 0.4318,  alpha_pi:  0.5, limits_deg: [-110.0, 170.0]}
  - {name: wrist_bend,   a: 0.0,    d: 0.0,     alpha_pi: -0.5, limits_deg: [-100.0, 100.0]}
  - {name: wrist_swivel, a: 0.0,    d: 0.0,     alpha_pi:  0.0, limits_deg: [-266.0, 266.0]}
