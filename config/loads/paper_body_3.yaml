# The paper's rigid body 3: 50 kg, edges a, b, c along body x, y, z (m).
/**/crane_dynamics:
  ros__parameters:
    load:
      size_m: [1.6, 0.5, 0.15625]
