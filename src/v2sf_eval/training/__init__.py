"""Training the benchmark's baselines (``v2sf-eval train``): one network per fish and method.

- :mod:`~v2sf_eval.training.networks`: the paper's [128, 64] ELU MLP and its export to a policy file;
- :mod:`~v2sf_eval.training.checkpoints`: resumable state in safetensors;
- :mod:`~v2sf_eval.training.imitation`, :mod:`~v2sf_eval.training.inverse_dynamics`: behaviour cloning
  (``blm_il``) and BCO's inverse-dynamics model (``bco``);
- :mod:`~v2sf_eval.training.ppo`: PPO (skrl) on the native batched environment;
- :mod:`~v2sf_eval.training.methods`: the methods by name, and what each trains.
"""
