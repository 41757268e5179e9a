# Hand-written turning gaits of the quadruped (loaded by dedsctl.backends.gaits; `dedsctl simulate
# --policy gait:turn-ccw`).  Each gait is a state -> action policy over *observed* predicate states
# (p1 p2 p3 p4 p5); `cycle` is the central cycle in execution order, `entry` leads from the initial
# stance (11001) into it.  Actions are spelled as the supervisor names composites: inferior ◁ primary.
#
# Mechanism (docs/robot.md, "The turning gait"): contact φ1 on the tripod that omits the moving leg's
# counter-clockwise neighbour places that foot counter-clockwise around the body (filling the gap the
# neighbour leaves), and the tripod it balances is exactly the support the neighbour's swing needs, so
# the legs step in ccw order 0, 1, 2, 3.  Conditioning φ2 inferior to each contact turns the body on
# the three stance legs during the swing toward centred hip yaws.  The mirror image (tripod omitting the
# cw neighbour, legs stepping 1, 0, 3, 2) turns clockwise.
turn-ccw:
  description: counter-clockwise turn, four three-legged stances, one composite per transition
  entry:
    "11001": "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg0,leg2,leg3)->leg0"
  cycle:
    - {state: "10010", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg0,leg2,leg3)->leg0", next: "11000"}
    - {state: "11000", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg0,leg1,leg3)->leg1", next: "01100"}
    - {state: "01100", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg0,leg1,leg2)->leg2", next: "00110"}
    - {state: "00110", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg1,leg2,leg3)->leg3", next: "10010"}
turn-cw:
  description: clockwise turn, the mirror image of turn-ccw
  entry:
    "11001": "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg1,leg2,leg3)->leg1"
  cycle:
    - {state: "11000", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg0,leg1,leg2)->leg0", next: "10010"}
    - {state: "10010", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg0,leg1,leg3)->leg3", next: "00110"}
    - {state: "00110", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg0,leg2,leg3)->leg2", next: "01100"}
    - {state: "01100", action: "conditioning(leg0,leg1,leg2,leg3)->yaw ◁ contact(leg1,leg2,leg3)->leg1", next: "11000"}
turn-ccw-two-phase:
  description: >-
    counter-clockwise turn with the foot placement and the body rotation as separate transitions
    (contact alone, then conditioning with all four feet planted); half the rotation per transition
  entry: {}
  cycle:
    - {state: "11001", action: "contact(leg0,leg1,leg3)->leg1", next: "01100"}
    - {state: "01100", action: "conditioning(leg0,leg1,leg2,leg3)->yaw", next: "01101"}
    - {state: "01101", action: "contact(leg0,leg1,leg2)->leg2", next: "00110"}
    - {state: "00110", action: "conditioning(leg0,leg1,leg2,leg3)->yaw", next: "00111"}
    - {state: "00111", action: "contact(leg1,leg2,leg3)->leg3", next: "10010"}
    - {state: "10010", action: "conditioning(leg0,leg1,leg2,leg3)->yaw", next: "10011"}
    - {state: "10011", action: "contact(leg0,leg2,leg3)->leg0", next: "11000"}
    - {state: "11000", action: "conditioning(leg0,leg1,leg2,leg3)->yaw", next: "11001"}
