name: grid_world_n3_s0
initial: r0c0
states:
  r0c1: [surveil]
  r0c2: [gather]
  r1c0: []
  r1c1: [recharge]
  r1c2: [upload]
  r2c1: []
  r2c2: []
  r0c0: []
edges:
- [r0c0, r0c1, 2]
- [r0c0, r1c0, 2]
- [r0c1, r0c0, 2]
- [r0c1, r0c2, 2]
- [r0c1, r1c1, 1]
- [r0c2, r0c1, 2]
- [r0c2, r1c2, 1]
- [r1c0, r0c0, 2]
- [r1c0, r1c1, 2]
- [r1c1, r0c1, 1]
- [r1c1, r1c0, 2]
- [r1c1, r1c2, 1]
- [r1c1, r2c1, 2]
- [r1c2, r0c2, 1]
- [r1c2, r1c1, 1]
- [r1c2, r2c2, 1]
- [r2c1, r1c1, 2]
- [r2c1, r2c2, 2]
- [r2c2, r1c2, 1]
- [r2c2, r2c1, 2]
formula: GF gather & GF upload
optimize: upload
observable: [gather, surveil, upload]
decoys: [recharge]
observation: sequence
description: 'Family member; generator: family("grid_seq", 3, 0) in milp_opacity.ts.families.
  Grid world 3x3, sequence observation model. A long-period case: the sequence optimum
  is J_rho = J* = 2 with period 16 (global; milp with max_period=16, about 250 s),
  where a 60-s default solve ends with J_rho = 4 within P <= 8 (a correct bounded
  answer) and the reference solver cannot reach a 16-state loop.'
