# Cartesian impedance control of the tcp (rfl/control/impedance.py). Units: N/m, Nm/rad, s.
defaults:
  - controller_schema
name: impedance
stiffness: [1500.0, 1500.0, 1500.0, 60.0, 60.0, 60.0]
damping_ratio: 1.0
apparent_mass: [2.0, 2.0, 2.0, 0.05, 0.05, 0.05]   # kg, kg m^2: for D = 2 zeta sqrt(K m)
min_damping: [20.0, 20.0, 20.0, 1.0, 1.0, 1.0]     # N s/m, Nm s/rad: keeps force axes damped
filter_time_constant_s: 0.02                      # set-point low-pass (smooth torques)
null_stiffness: 10.0                              # Nm/rad, posture in the null space
pinv_damping: 1.0e-4
adaptive: false
