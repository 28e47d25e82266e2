# The paper's literal initial condition: eta = 0.5 m with zeta = rho0 = 1.5 m, a rope stretched by
# 8 cm (8.1 kN at the start, slack for about a third of the first 5 s). Give after
# paper_cycle.yaml. See docs/model.md, "Initial state". That 8.1 kN yank on the tip would tip
# the crane off its pads at t = 0 (docs/model.md, "The crane on its outriggers": the start is
# refused with the stability outputs on), so this study of the paper's numbers runs without them.
/**/crane_dynamics:
  ros__parameters:
    initial_load:
      hook_depth: given
      zeta_m: 1.5
    stability:
      outputs: false
