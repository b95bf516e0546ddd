# RecurrentPPO (sb3-contrib) hyperparameters, RL-Zoo format (keyed by env id); see ppo.yml. The LSTM sees one
# step at a time: train FingerGrasp with env_kwargs history 0 (the recurrent state replaces the stacked history).
TendonHand/FingerGrasp-v0:
  n_envs: 4
  n_timesteps: !!float 1.5e5
  policy: MlpLstmPolicy
  normalize: "dict(norm_obs=True, norm_reward=True)"
  env_kwargs:
    history: 0
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, enable_critic_lstm=True, log_std_init=-0.5)"

TendonHand/HandGrasp-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: MultiInputLstmPolicy
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 600
  batch_size: 100
  n_epochs: 10
  gamma: 0.99
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(net_arch=[128], lstm_hidden_size=128, log_std_init=-1.0)"

TendonHand/BlindGrasp-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: MultiInputLstmPolicy
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 750
  batch_size: 150
  n_epochs: 10
  gamma: 0.995
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(net_arch=[128], lstm_hidden_size=128, log_std_init=-1.0)"

TendonHand/FingerBenchAdaptive-v1: &bench
  n_envs: 1
  n_timesteps: !!float 1e4
  policy: MlpLstmPolicy
  normalize: true
  n_steps: 512
  batch_size: 128
  n_epochs: 4
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=32)"
TendonHand/FingerBench-v1: *bench
TendonHand/FingerBenchDistalOnly-v1: *bench
