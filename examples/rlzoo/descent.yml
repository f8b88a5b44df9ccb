# RL Zoo (rl_zoo3) hyperparameters for the descent envs: our PPO baseline's settings
# (baselines/hyperparams.py). Train with
#   python -m rl_zoo3.train --algo ppo --env descent_env/Descent-v0 --gym-packages descent_env \
#       --conf-file examples/rlzoo/descent.yml -n 200000
descent_env/Descent-v0: &descent
  n_envs: 16
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.995}"
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0)"
descent_env/Bench-l218-like-v1: *descent
descent_env/Bench-procedural-v1: *descent
