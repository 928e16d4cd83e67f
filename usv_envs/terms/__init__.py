"""Observations, rewards, terminations and infos: the term tables (:mod:`~usv_envs.terms.tables`),
the compiled rows (:mod:`~usv_envs.terms.rows`) and the loop over them
(:mod:`~usv_envs.terms.kernel`), the numpy reference (:mod:`~usv_envs.terms.features`), user
terms (:mod:`~usv_envs.terms.custom`) and the info entries (:mod:`~usv_envs.terms.info`)."""
