# SAC hyperparameters, RL-Zoo format (keyed by env id); see ppo.yml.
TendonHand/FingerGrasp-v0:
  n_envs: 1
  n_timesteps: !!float 1.5e5
  policy: MlpPolicy
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 3e-4
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 2
  policy_kwargs: "dict(net_arch=[64, 64])"

TendonHand/HandGrasp-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: MultiInputPolicy
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 3e-4
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[128, 128])"

TendonHand/BlindGrasp-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: MultiInputPolicy
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 3e-4
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.995
  train_freq: 4
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[128, 128])"

TendonHand/FingerBenchAdaptive-v1: &bench
  n_envs: 1
  n_timesteps: !!float 1e4
  policy: MlpPolicy
  normalize: true
  learning_starts: 1000
  batch_size: 64
  train_freq: 8
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"
TendonHand/FingerBench-v1: *bench
TendonHand/FingerBenchDistalOnly-v1: *bench
