"""An ensemble SAC (REDQ) for marl_uav, registered from outside the package
(``marl_uav_ensemble_sac.redq``)."""
