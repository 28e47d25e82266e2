# The paper's rigid body 2: 50 kg, edges a, b, c along body x, y, z (m).
/**/crane_dynamics:
  ros__parameters:
    load:
      size_m: [0.8, 0.5, 0.3125]
