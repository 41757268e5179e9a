# The curriculum of Hart, Sen & Grupen (§VI): three stages, each learning one program by the MMI and
# handing it on as one action of the next (docs/dexter.md, "Curriculum").  Stages 2 and 3 draw their
# ε steps among the actions tried least (measured on four unseen seed sets, stage 2 lower on one of them:
# docs/results.md, fourteenth and fifteenth revisions); stage 1 keeps the paper's uniform draw.
#   dedsctl curriculum robots/dexter/curriculum.yaml --out runs/curriculum [--trials 10 --jobs 2]
robot: dexter
evaluation:
  episodes: 50                # achievable episodes per policy (greedy, reference, random) and stage
stages:
  - name: SaccadeTrack        # stage 1 (Fig. 3): S1 = (p_saccade, p_track)
    spec: ../../specs/dexter-stage1.yaml
    task: mmi
    episodes: 25
    programs: []
  - name: ReachGrab           # stage 2 (Fig. 6): SaccadeTrack learned in stage 1 is one action
    spec: ../../specs/dexter-stage2.yaml
    task: mmi
    episodes: 25
    programs: [SaccadeTrack]
    learning:                 # an ε step takes an action tried least in its state (docs/mmi.md, epsilon_draw)
      epsilon_draw: least-tried
  - name: VisualInspect       # stage 3 (Fig. 9; its caption says 50 episodes, the text 25 for the others)
    spec: ../../specs/dexter-stage3.yaml
    task: mmi
    episodes: 25
    programs: [ReachGrab]
    learning:
      epsilon_draw: least-tried
