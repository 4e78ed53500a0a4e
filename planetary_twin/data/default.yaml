# The default gearbox of planetary_twin: case2.yaml plus a tangential position error
# of -200 um on planet 1 (negative = against the sense of rotation; see
# docs/conventions.md). Everything else and every assumption as in case2.yaml:
# Gu & Velex (2012), Table 1, case 2: 72/26/124 teeth, four equally spaced planets
# meshing in phase ((72 + 124) / 4 = 49 and 72 / 4 integer).
#
# Assumptions (the paper's table is only partly legible; see docs/model.md):
# - normal module 1.81 mm, normal pressure angle 20 deg, face width 25 mm;
# - helix angle 13.4459 deg: the value for which case 1 (73 + 26 teeth) has the
#   listed centre distance 92.12 mm with no profile shift; case 2 keeps the same
#   cutter, centre distance and tip diameters, so its meshes run at an operating
#   transverse pressure angle of 22.0 deg (the profile shift sum is implicit; the
#   planet is taken unshifted, which fixes its tooth thickness and so the sun-ring
#   mesh phase);
# - mean mesh stiffness 20 N/(mm um) per unit face width (ISO 6336 c_gamma) = 5e8 N/m;
# - masses and inertias: steel bodies derived from the geometry (model.py, _masses);
# - floating sun (the paper's baseline in Fig. 11-17: planets 1 and 3 share the
#   overload of planet 1): sun bearing 1e6 N/m; carrier 1e8 N/m; ring 1e9 N/m; planet
#   pins 1e8 N/m (Fig. 15-17 "floating planets" use 1e6 N/m); the sun is torsionally free (driven by the input torque), the ring (reaction member) held by
#   1e9 N/m at its base radius, the carrier's output shaft 1e8 N/m at its radius;
# - damping: Rayleigh, 3 % at the lowest and highest mesh-dominated natural frequency.
name: "planetary_twin default gearbox: Table 1 case 2 with a 200 um tangential error on planet 1"
description: "Case 2 of Gu & Velex (2012); planet 1 sits 200 um behind its pinhole (against the rotation), the paper's negative tangential error: it engages first and carries most"
gears:
  sun: {teeth: 72, tip_diameter_mm: 139.7}
  planet: {teeth: 26, tip_diameter_mm: 51.6}
  ring: {teeth: 124, tip_diameter_mm: 229.4}
  normal_module_mm: 1.81
  normal_pressure_angle_deg: 20.0
  helix_angle_deg: 13.4459
  face_width_mm: 25.0
  centre_distance_mm: 92.12
planets:
  count: 4
  errors:
    - {planet: 1, radial_um: 0.0, tangential_um: -200.0}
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
