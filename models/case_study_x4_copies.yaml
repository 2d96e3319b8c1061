name: case_copies_k4
initial: q0_0
states:
  q0_0: []
  q1_0: [upload]
  q2_0: [gather]
  q3_0: [recharge]
  q0_1: []
  q1_1: [upload]
  q2_1: [gather]
  q3_1: [recharge]
  q0_2: []
  q1_2: [upload]
  q2_2: [gather]
  q3_2: [recharge]
  q0_3: []
  q1_3: [upload]
  q2_3: [gather]
  q3_3: [recharge]
edges:
- [q0_0, q1_0, 1]
- [q1_0, q0_0, 1]
- [q0_0, q2_0, 2]
- [q2_0, q1_0, 1]
- [q2_0, q3_0, 2]
- [q3_0, q0_0, 2]
- [q0_1, q1_1, 1]
- [q1_1, q0_1, 1]
- [q0_1, q2_1, 2]
- [q2_1, q1_1, 1]
- [q2_1, q3_1, 2]
- [q3_1, q0_1, 2]
- [q0_2, q1_2, 1]
- [q1_2, q0_2, 1]
- [q0_2, q2_2, 2]
- [q2_2, q1_2, 1]
- [q2_2, q3_2, 2]
- [q3_2, q0_2, 2]
- [q0_3, q1_3, 1]
- [q1_3, q0_3, 1]
- [q0_3, q2_3, 2]
- [q2_3, q1_3, 1]
- [q2_3, q3_3, 2]
- [q3_3, q0_3, 2]
- [q0_0, q0_1, 1]
- [q0_1, q0_0, 1]
- [q0_1, q0_2, 1]
- [q0_2, q0_1, 1]
- [q0_2, q0_3, 1]
- [q0_3, q0_2, 1]
- [q0_3, q0_0, 1]
- [q0_0, q0_3, 1]
formula: GF gather & GF upload
optimize: upload
observable: [gather, upload]
decoys: [recharge]
observation: set
description: 'Family member; generator: family("case_copies", 4, 0) in milp_opacity.ts.families.
  Four copies of the case study, their q0 states joined in a two-way ring of weight-1
  edges. Known optimum (closed form): J* = J_rho = 4, period 8 (no decoy loop through
  recharge weighs less than 8), gamma = recharge, k = 1.'
expected: {J_star: 4, J_rho: 4, period: 8, gamma: recharge, k: 1}
