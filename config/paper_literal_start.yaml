# The paper's literal initial condition: eta = 0.5 m with zeta = rho0 = 1.5 m, a rope stretched by
# 8 cm (8.1 kN at the start, slack for about a third of the first 5 s). Give after
# paper_cycle.yaml. See docs/model.md, "Initial state".
/**/crane_dynamics:
  ros__parameters:
    initial_load:
      hook_depth: given
      zeta_m: 1.5
