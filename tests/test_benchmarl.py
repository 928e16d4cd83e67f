"""BenchMARL runs its multi-agent algorithms on the formation task."""

import pytest

pytest.importorskip("benchmarl", reason='needs the benchmarl extra: pip install -e ".[benchmarl]"')

from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models import MlpConfig

from usv_envs import ConfigError
from usv_envs.envs.benchmarl_task import formation_task


def _experiment(algorithm, tmp_path, iterations):
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters = iterations
    config.max_n_frames = None
    config.on_policy_collected_frames_per_batch = 200
    config.on_policy_n_envs_per_worker = 4
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 100
    config.off_policy_collected_frames_per_batch = 200
    config.off_policy_n_envs_per_worker = 4
    config.off_policy_n_optimizer_steps = 2
    config.off_policy_train_batch_size = 64
    config.off_policy_memory_size = 1000
    config.evaluation = False
    config.render = False
    config.loggers = ["csv"]
    config.create_json = True
    config.save_folder = str(tmp_path)
    model = MlpConfig.get_from_yaml()
    model.num_cells = [32, 32]
    return Experiment(
        task=formation_task(action_mode="residual", scenario="random", max_cycles=25),
        algorithm_config=algorithm.get_from_yaml(),
        model_config=model,
        critic_model_config=model,
        seed=0,
        config=config,
    )


def test_mappo_trains_two_iterations(tmp_path):
    experiment = _experiment(MappoConfig, tmp_path, iterations=2)
    experiment.run()
    assert experiment.n_iters_performed == 2
    assert experiment.total_frames == 400
    assert list(tmp_path.glob("**/*.csv")), "the csv logger wrote nothing"


@pytest.mark.parametrize("algorithm", [IppoConfig, MasacConfig])
def test_ippo_and_masac_run(algorithm, tmp_path):
    experiment = _experiment(algorithm, tmp_path, iterations=1)
    experiment.run()
    assert experiment.n_iters_performed == 1


def test_bad_task_arguments_fail_at_once():
    with pytest.raises(ConfigError, match="frameskip"):
        formation_task(frameskip=4)
    with pytest.raises(ConfigError, match="do not render"):
        formation_task(render_mode="rgb_array")  # the batched env would refuse it in a worker
