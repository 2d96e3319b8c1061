name: road_network_n5_s0
initial: j0
states:
  j1: [surveil]
  j2: [gather]
  j3: [recharge]
  j4: [upload]
  j0: []
edges:
- [j0, j4, 5]
- [j1, j2, 2]
- [j2, j1, 2]
- [j2, j3, 6]
- [j3, j2, 6]
- [j3, j4, 4]
- [j4, j0, 5]
- [j4, j3, 4]
formula: GF gather & GF upload
optimize: upload
observable: [gather, surveil, upload]
decoys: [recharge]
observation: set
description: 'Family member; generator: family("road", 5, 0) in milp_opacity.ts.families.
  Road network, 5 junctions. Optimum J_rho = J* = 20 (milp/HiGHS, global), with period
  40 and k = 2; the reference solver at its default bounds (loop <= 8 steps) and the
  enumeration both report ''infeasible'': the optimal loops are 8 and 10 steps long.'
expected: {J_star: 20, J_rho: 20}
