# Probe eccentricity_force: transverse B-mode views of the large vessel under full-face contact
# at 0/5/15/25 N (indentation = F / phantom stiffness); eccentricity of the fitted lumen.
name: eccentricity_force
seed: 1
goal:
  waypoints:
    - {t: 0.0, xyz: [-0.04, 0.01, 0.0], rpy: [0, 0, 1.5708]}
