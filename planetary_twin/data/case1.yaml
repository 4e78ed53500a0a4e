# Gu & Velex (2012), Table 1, case 1: the experimental set of Ligata, Kahraman and
# Singh (73/26/125 teeth, four planets, floating sun).
#
# Assumptions (see case2.yaml and docs/model.md for the common ones):
# - helix angle 13.4459 deg, for which (73 + 26) x 1.81 / (2 cos beta) = 92.12 mm:
#   no profile shift; tip diameters as listed in Table 1;
# - (73 + 125) / 4 = 49.5: four equally spaced planets cannot be assembled; the planets
#   sit at the nearest assemblable angles, multiples of 360/198 deg:
#   0, 89.0909, 180, 269.0909 deg;
# - floating sun: 1e6 N/m radial bearing stiffness (the pins, ring and carrier as
#   in case 2).
# The paper's Fig. 7 adds a 70 um tangential error on planet 1; with our sign convention
# (docs/conventions.md) the one that leaves only two planets loaded at low torque
# (planets 1 and 3) is planet 1 behind its pinhole:
#   planetary-twin static case1 --torque 100,200,500,1000 --error 1:0:-70
name: "Gu & Velex 2012, Table 1 case 1 (experimental set, floating sun)"
description: "73/26/125 helical planetary, 4 planets, floating sun, rotating carrier"
gears:
  sun: {teeth: 73, tip_diameter_mm: 139.7}
  planet: {teeth: 26, tip_diameter_mm: 51.6}
  ring: {teeth: 125, tip_diameter_mm: 229.4}
  normal_module_mm: 1.81
  normal_pressure_angle_deg: 20.0
  helix_angle_deg: 13.4459
  face_width_mm: 25.0
  centre_distance_mm: 92.12
planets:
  count: 4
  angles_deg: [0.0, 89.0909091, 180.0, 269.0909091]
reaction_member: ring
material:
  density_kg_m3: 7850.0
supports:
  sun: {x_n_per_m: 1.0e6, y_n_per_m: 1.0e6, theta_nm_per_rad: 0.0}
  ring: {x_n_per_m: 1.0e9, y_n_per_m: 1.0e9, theta_n_per_m: 1.0e9}
  carrier: {x_n_per_m: 1.0e8, y_n_per_m: 1.0e8, theta_n_per_m: 1.0e8}
  planet_pin_n_per_m: 1.0e8
mesh:
  stiffness_per_width_n_per_mm_um: 20.0
damping:
  ratio: 0.03
