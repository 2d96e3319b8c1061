name: case_chain_k3
initial: q0
states:
  q0: []
  q1: [upload]
  q2: [gather]
  q3: [recharge]
  q0_q1_1: []
  q0_q1_2: []
  q0_q1_3: []
  q1_q0_1: []
  q1_q0_2: []
  q1_q0_3: []
  q0_q2_1: []
  q0_q2_2: []
  q0_q2_3: []
  q2_q1_1: []
  q2_q1_2: []
  q2_q1_3: []
  q2_q3_1: []
  q2_q3_2: []
  q2_q3_3: []
  q3_q0_1: []
  q3_q0_2: []
  q3_q0_3: []
edges:
- [q0, q0_q1_1, 1]
- [q0_q1_1, q0_q1_2, 1]
- [q0_q1_2, q0_q1_3, 1]
- [q0_q1_3, q1, 1]
- [q1, q1_q0_1, 1]
- [q1_q0_1, q1_q0_2, 1]
- [q1_q0_2, q1_q0_3, 1]
- [q1_q0_3, q0, 1]
- [q0, q0_q2_1, 2]
- [q0_q2_1, q0_q2_2, 2]
- [q0_q2_2, q0_q2_3, 2]
- [q0_q2_3, q2, 2]
- [q2, q2_q1_1, 1]
- [q2_q1_1, q2_q1_2, 1]
- [q2_q1_2, q2_q1_3, 1]
- [q2_q1_3, q1, 1]
- [q2, q2_q3_1, 2]
- [q2_q3_1, q2_q3_2, 2]
- [q2_q3_2, q2_q3_3, 2]
- [q2_q3_3, q3, 2]
- [q3, q3_q0_1, 2]
- [q3_q0_1, q3_q0_2, 2]
- [q3_q0_2, q3_q0_3, 2]
- [q3_q0_3, q0, 2]
formula: GF gather & GF upload
optimize: upload
observable: [gather, upload]
decoys: [recharge]
observation: set
description: 'Family member; generator: family("case_chain", 3, 0) in milp_opacity.ts.families.
  The case study with every edge stretched through 3 unlabelled states (k+1 = 4 hops
  of the edge''s weight): every cost x4. Known optimum (closed form): J* = J_rho =
  16, period 32, gamma = recharge, k = 1.'
expected: {J_star: 16, J_rho: 16, period: 32, gamma: recharge, k: 1}
