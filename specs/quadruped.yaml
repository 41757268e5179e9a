name: quadruped
description: Four-legged walker (Huber & Grupen); tripod stances and posture conditioning.
resources:
  leg: [leg0, leg1, leg2, leg3]
  orientation: [yaw]
laws:
  contact:        # phi1: contact configuration control
    input: {type: leg, size: 3}
    output: {type: leg, size: 1, from: input}
  conditioning:   # phi2: kinematic conditioning
    input: {type: leg, size: 4}
    output: {type: orientation, size: 1}
predicates:
  p1: {law: contact, input: [leg1, leg2, leg3]}
  p2: {law: contact, input: [leg0, leg2, leg3]}
  p3: {law: contact, input: [leg0, leg1, leg3]}
  p4: {law: contact, input: [leg0, leg1, leg2]}
  p5: {law: conditioning, input: [leg0, leg1, leg2, leg3]}
concurrency: 3
constraints:
  safety:
    stable: p1 | p2 | p3 | p4
  domain:
    opposing_tripods: "!(p1 & p3) & !(p2 & p4)"
