"""The model: the laws of the vessels, the sea, the guidance, the observer and the controller,
pure functions over frozen parameter records (docs/model.md), and the paths they follow. No
batching here: :mod:`usv_envs.core` runs these laws over envs x vessels."""
