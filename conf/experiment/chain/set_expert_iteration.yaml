# Expert iteration with the set-encoder student across layouts (issue 37; docs/distillation.md
# "Past the teacher: how to run"). Read by the chain app, not an experiment= option:
#   python -m marl_uav.experiments.chain conf/experiment/chain/set_expert_iteration.yaml \
#     --out outputs/chain/set_seed0 seed=0
# The same command resumes a killed chain (finished stages are skipped). Stages: DAgger until
# its curve is flat (the cheap teacher, then the planner's default budget), the SAC + critic LN
# fine-tune from its student with a fading behaviour-cloning term, then a second DAgger round
# from the fine-tuned actor, which is its teacher's proposal.

# train overrides of every stage (then the command line's, then the stage's own)
common:
  - scenario=paper_resample
  - model.obs_encoder=set
  - trainer.num_threads=1
# the stages in order, each a run folder <out>/<name>
stages:
  # DAgger: 12 rounds of 4,000 labels with the cheap 64x30x1 teacher, then 256x30x3 (the
  # planner's default) until 2 evaluations under it bring no new best by 0.05 AoI
  - name: dagger
    overrides:
      - algorithm=dagger
      - trainer.frames_per_batch=4000
      - trainer.eval_every_frames=4000
      - trainer.checkpoint_every_frames=4000
      - algorithm.student_proposal=true
      - algorithm.bc_updates=3000
      - algorithm.updates_per_round=1500
      - algorithm.teacher_rounds=[0,12]
      - algorithm.teacher_samples=[64,256]
      - algorithm.teacher_iterations=[1,3]
    until_flat:
      step_frames: 8000
      max_frames: 64000
      patience: 2
      min_delta: 0.05
  # the fine-tune from the DAgger student: demonstrations of the planner with the student as
  # its proposal, the critic warm-up, behaviour cloning fading over the first 60,000 frames
  # (where issue 26's fine-tunes forgot their students); 100,000 frames at the standard cadence
  - name: finetune
    init_actor_from: dagger
    overrides:
      - algorithm=sac_critic_ln_finetune
      - budget=standard
      - trainer.total_frames=100000
      - algorithm.teacher_proposal=true
      - algorithm.bc_coef=1.0
      - algorithm.bc_schedule=linear
      - algorithm.bc_frames=60000
  # the second DAgger round: the fine-tuned actor as the start and as the teacher's proposal,
  # 4 cheap rounds, then the default teacher until flat
  - name: dagger2
    init_actor_from: finetune
    overrides:
      - algorithm=dagger
      - trainer.frames_per_batch=4000
      - trainer.eval_every_frames=4000
      - trainer.checkpoint_every_frames=4000
      - algorithm.student_proposal=true
      - algorithm.bc_updates=1500
      - algorithm.updates_per_round=1500
      - algorithm.teacher_rounds=[0,4]
      - algorithm.teacher_samples=[64,256]
      - algorithm.teacher_iterations=[1,3]
    until_flat:
      step_frames: 8000
      max_frames: 32000
      patience: 2
      min_delta: 0.05
