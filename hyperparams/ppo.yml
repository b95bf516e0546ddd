# PPO hyperparameters, RL-Zoo format (keyed by env id), read by both trainers:
#   python -m experiments.train --algo ppo --env TendonHand/FingerGrasp-v0
#   python -m rl_zoo3.train --algo ppo --env TendonHand/FingerGrasp-v0 --gym-packages envs --conf-file hyperparams/ppo.yml
# n_envs is what the 2-core development machine affords (the trainer's --n-envs overrides it).

# one finger at 50 Hz, 1-D observation with its own history (env option `history`): small MLP, normalised
# observations and returns (tensions ~0-45 N and excursions ~0.03 m differ by 3 orders of magnitude)
TendonHand/FingerGrasp-v0:
  n_envs: 4
  n_timesteps: !!float 1.5e5
  policy: MlpPolicy
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"

# the hand on the arm (Dict observation, 12-D action) at ~50 env steps/s per core: a short budget
TendonHand/HandGrasp-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: MultiInputPolicy
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 600
  batch_size: 100
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0)"

TendonHand/BlindGrasp-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: MultiInputPolicy
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 750
  batch_size: 150
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0)"

# the measurement benches (reward 0 by design: nothing to learn; listed so that both trainers run on them)
TendonHand/FingerBenchAdaptive-v1: &bench
  n_envs: 1
  n_timesteps: !!float 1e4
  policy: MlpPolicy
  normalize: true
  n_steps: 1024
  batch_size: 64
  n_epochs: 4
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(net_arch=[64, 64])"
TendonHand/FingerBench-v1: *bench
TendonHand/FingerBenchDistalOnly-v1: *bench
